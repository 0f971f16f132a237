"""IC3 proves a real battery pass (issue 16): group widening of verifier.sat.ic3.IC3.widen.

``energy-safe`` on fig6_3 with 6 units, the battery monitor and the corrected replanner (margin upper) passes on
the explicit engine; IC3 without widening ran out of any test budget on it (thousands of lemmas "low = k and
manager = m", one battery level at a time).  With widening IC3 proves it; the invariant is written as a certificate
and validated by the independent checker (verifier.mission.energy_certificate.validate_energy, another SAT
backend).  The widened atoms are negative ("not in state q"); certificates carry them as ``true`` literals, and a
tampered widened clause is rejected.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from verifier.checks.mission import run_mission_check
from verifier.checks.mission_replan import replan_setup
from verifier.checks.outcome import Context
from verifier.checks.proofs import validate_certificate
from verifier.formats.io import load_model
from verifier.formats.properties import CheckSpec
from verifier.mission.energy_certificate import energy_certificate
from verifier.mission.energy_encoding import EnergyEncoding, energy_safe_formula, make_energy_problem
from verifier.result import Verdict
from verifier.sat.certificate import write_certificate
from verifier.sat.encoding import atom_holds, negated_atom
from verifier.sat.ic3 import check_ic3

ROOT = Path(__file__).resolve().parents[2]
AUV = ROOT / "models" / "auv"
FIG63 = AUV / "missions" / "fig6_3.txt"
CONSUMPTION = AUV / "missions" / "consumption.toml"

pytestmark = pytest.mark.slow


def _spec(kind="energy-safe", **extra):
    opts = {"policy": str(AUV / "manager.toml"), "mission": str(FIG63), "environment": "vehicle", "battery": "6",
            "resolution": "1.0", "tolerance": "0.1", "monitor": "true", "margin": "upper",
            "consumption": str(CONSUMPTION), **extra}
    return CheckSpec(kind, kind, (AUV / "auv.wmod").resolve(), opts)


@pytest.fixture(scope="module")
def proved(tmp_path_factory):
    spec = _spec()
    setup, build, _ = replan_setup(spec, load_model(spec.model), Context())
    system = build()
    enc = EnergyEncoding(system)
    problem = make_energy_problem(enc, energy_safe_formula(enc))
    r = check_ic3(problem, deadline=time.monotonic() + 240)
    assert r.verdict is Verdict.PASS, (r.reason, r.stats)
    cert = energy_certificate(spec, setup, system, enc, r.proof, via="any", nominal=[], predicate=None,
                              engine={"name": "sat", "method": "ic3", "solver": "cadical195"})
    path = write_certificate(tmp_path_factory.mktemp("ic3bat") / "energy-safe.json", cert)
    return enc, r, path


def test_ic3_proves_the_battery_pass_and_the_certificate_validates(proved):
    enc, r, path = proved
    assert r.stats["widened"] > 0
    assert any(q < 0 for cb in r.proof.cubes for _c, q in cb), "no widened clause in the invariant"
    v = validate_certificate(path)
    assert v.valid, v.message
    doc = json.loads(path.read_text())
    assert any(lit[2] is True for cl in doc["clauses"] for lit in cl)


def test_the_explicit_engine_agrees():
    out = run_mission_check(_spec(engine="explicit"), load_model(_spec().model), Context())
    assert out.error is None and out.verdict == "pass"


def test_a_tampered_widened_clause_is_rejected(proved, tmp_path):
    _enc, _r, path = proved
    doc = json.loads(path.read_text())
    # a widened clause "low in S or ...": flip one of its true literals to false -> no longer the proved clause
    for n, cl in enumerate(doc["clauses"]):
        if any(lit[2] is True for lit in cl):
            doc["clauses"][n] = [[lit[0], lit[1], False] for lit in cl if lit[2] is True][:1]
            break
    bad = tmp_path / "tampered.json"
    bad.write_text(json.dumps(doc))
    assert not validate_certificate(bad).valid


def test_negative_atoms():
    assert negated_atom(3, 0) == (3, -1) and negated_atom(3, 2) == (3, -3)
    assert atom_holds((0, 0, 0, 1), (3, 1)) and not atom_holds((0, 0, 0, 1), negated_atom(3, 1))
    assert atom_holds((0, 0, 0, 2), negated_atom(3, 1))


# ------------------------------------------------------------------ mutated consumption models, both engines

MUTATIONS = {
    # the battery monitor warns in time for a payload 20 times hungrier: still safe
    "hungry-payload": ([("bat = 0.02", "bat = 0.4"), ("cam = 0.04", "cam = 0.8")], "pass"),
    # three units to keep on arrival: 6 units cannot cover the way home and the reserve
    "more-reserve": ([("reserve = 1.0", "reserve = 3.0")], "fail"),
    # propulsion twice as hungry: the way home costs more than the battery holds
    "hungry-propulsion": ([("per_metre = 0.2", "per_metre = 0.4")], "fail"),
}


@pytest.mark.parametrize("name", sorted(MUTATIONS))
def test_mutated_consumption_models_give_the_expected_verdict_on_both_engines(name, tmp_path):
    edits, expect = MUTATIONS[name]
    text = CONSUMPTION.read_text()
    for old, new in edits:
        assert old in text
        text = text.replace(old, new)
    cons = tmp_path / "consumption.toml"
    cons.write_text(text)
    outs = {}
    for engine in ("explicit", "sat"):
        spec = _spec(engine=engine, consumption=str(cons))
        outs[engine] = run_mission_check(spec, load_model(spec.model), Context(certificate_dir=tmp_path))
        assert outs[engine].error is None
    ex, sat = outs["explicit"], outs["sat"]
    assert ex.verdict == sat.verdict == expect, (ex.verdict, sat.verdict, sat.result.reason)
    assert sat.result.engine == "sat"
    if expect == "fail":
        assert sat.replayed is True and sat.replay_message.startswith("confirmed"), sat.replay_message
    else:
        assert sat.result.proof is not None and validate_certificate(Path(sat.result.proof.certificate)).valid


def test_the_unmutated_model_passes_on_the_sat_runner_with_a_valid_certificate(tmp_path):
    spec = _spec(engine="sat")
    out = run_mission_check(spec, load_model(spec.model), Context(certificate_dir=tmp_path))
    assert out.error is None and out.verdict == "pass", out.result and out.result.reason
    assert out.result.method == "auto:ic3" and out.result.details["widened"] > 0
    assert validate_certificate(Path(out.result.proof.certificate)).valid
