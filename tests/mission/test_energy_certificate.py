"""Certificates of SAT proofs with the battery (verifier.mission.energy_certificate).

The proof is of a predicate IC3 proves at once (its value does not depend on the state), to keep the test short
(a real battery pass is proved and certified in tests/mission/test_energy_ic3.py); the certificate's plumbing
and its checker's obligations are the same for any invariant.  The real certificate validates; tampered ones (a
clause false initially, a clause naming an unknown state, another predicate, another consumption file, another
battery figure) are rejected.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from verifier.checks.mission import run_mission_check
from verifier.checks.outcome import Context
from verifier.checks.proofs import validate_certificate
from verifier.formats.io import load_model
from verifier.formats.properties import CheckSpec
from verifier.sat.certificate import CertificateError

ROOT = Path(__file__).resolve().parents[2]
AUV = ROOT / "models" / "auv"
FIG63 = AUV / "missions" / "fig6_3.txt"
CONSUMPTION = AUV / "missions" / "consumption.toml"
EASY = "mode == normal or mode != normal"

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def certified(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("energy-cert")
    opts = {"policy": str(AUV / "manager.toml"), "mission": str(FIG63), "environment": "vehicle", "battery": "6",
            "resolution": "1.0", "tolerance": "0.1", "monitor": "true", "margin": "upper",
            "consumption": str(CONSUMPTION), "engine": "sat", "predicate": EASY, "method": "ic3"}
    spec = CheckSpec("easy", "mission-invariant", (AUV / "auv.wmod").resolve(), opts)
    out = run_mission_check(spec, load_model(spec.model), Context(certificate_dir=tmp))
    assert out.error is None and out.verdict == "pass", (out.error, out.verdict, out.result and out.result.reason)
    assert out.result.engine == "sat" and out.result.proof.certificate
    return Path(out.result.proof.certificate)


def _tampered(path: Path, tmp_path: Path, fn) -> Path:
    doc = json.loads(path.read_text())
    fn(doc)
    out = tmp_path / f"tampered-{path.name}"
    out.write_text(json.dumps(doc))
    return out


def _checks(v):
    return {c.name: c for c in v.checks}


def test_the_certificate_validates(certified):
    v = validate_certificate(certified)
    assert v.valid, v.message
    c = _checks(v)
    assert c["consumption"].ok and c["init"].ok and c["consecution"].ok and c["property"].ok
    doc = json.loads(certified.read_text())
    assert doc["proof"]["kind"] == "invariant" and doc["joint"]["battery"]["battery"] == 6.0


def test_a_clause_false_initially_is_rejected(certified, tmp_path):
    p = _tampered(certified, tmp_path, lambda d: d["clauses"].append([["battery.low", "6", False]]))
    v = validate_certificate(p)
    assert not v.valid and not _checks(v)["init"].ok


def test_a_clause_that_blocks_a_reachable_state_is_not_inductive(certified, tmp_path):
    # the battery never stays full after the first charge: blocking "low = 5" excludes reachable states
    p = _tampered(certified, tmp_path, lambda d: d["clauses"].append([["battery.low", "5", False]]))
    v = validate_certificate(p)
    assert not v.valid and not _checks(v)["consecution"].ok


def test_an_unknown_state_is_rejected(certified, tmp_path):
    p = _tampered(certified, tmp_path, lambda d: d["clauses"].append([["battery.low", "99", False]]))
    v = validate_certificate(p)
    assert not v.valid and "unknown state" in v.message


def test_another_predicate_is_not_implied(certified, tmp_path):
    def change(d):
        d["property"]["predicate"] = "mode != return"

    v = validate_certificate(_tampered(certified, tmp_path, change))
    assert not v.valid and not _checks(v)["property"].ok


def test_another_consumption_file_is_rejected(certified, tmp_path):
    def change(d):
        d["joint"]["consumption"]["sha256"] = "0" * 64

    v = validate_certificate(_tampered(certified, tmp_path, change))
    assert not v.valid and not _checks(v)["consumption"].ok


def test_a_malformed_battery_table_is_an_error(certified, tmp_path):
    def change(d):
        d["joint"]["battery"]["resolution"] = "fine"

    with pytest.raises(CertificateError):
        validate_certificate(_tampered(certified, tmp_path, change))
