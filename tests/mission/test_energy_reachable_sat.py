"""``mission-reachable`` with a battery on the SAT engine (issue 16; verifier.checks.mission_replan_sat).

A witness is BMC's (or IC3's shortened) trace re-checked for exact energy and replayed by the battery simulator, as
the explicit engine's; a goal only the abstraction reaches is ``unknown``; an unreachable goal is an IC3 invariant
of "not goal" whose certificate the independent checker validates.  Verdicts equal the explicit engine's.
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

from test_replan_certificate import AUV, CONSUMPTION, TWO_PHASES

pytestmark = pytest.mark.slow

#: name -> (battery, monitor, expected verdict on both engines)
CASES = {"pass": ("2", "false", "pass"), "spurious": ("1", "false", "unknown"), "unreachable": ("2", "true", "fail")}


def _run(folder: Path, engine: str, battery: str, monitor: str, **extra):
    two = folder / "two.txt"
    two.write_text(TWO_PHASES)
    opts = {"policy": str(AUV / "manager.toml"), "mission": str(two), "environment": "vehicle", "battery": battery,
            "resolution": "1.0", "tolerance": "0.1", "monitor": monitor, "margin": "upper",
            "consumption": str(CONSUMPTION), "engine": engine, **extra}
    spec = CheckSpec("reach", "mission-reachable", (AUV / "auv.wmod").resolve(), opts)
    return run_mission_check(spec, load_model(spec.model), Context(certificate_dir=folder / engine, timeout=120.0))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for name, (battery, monitor, _) in CASES.items():
        folder = tmp_path_factory.mktemp(name)
        out[name] = {e: _run(folder, e, battery, monitor) for e in ("explicit", "sat")}
    return out


@pytest.mark.parametrize("name", sorted(CASES))
def test_sat_verdict_equals_explicit(runs, name):
    ex, sat = runs[name]["explicit"], runs[name]["sat"]
    assert ex.error is None and sat.error is None, (ex.error, sat.error)
    assert ex.verdict == sat.verdict == CASES[name][2]
    assert sat.result.engine == "sat" and not sat.result.delegated


def test_a_sat_witness_is_realisable_and_replayed(runs):
    out = runs["pass"]["sat"]
    assert out.replayed is True, out.replay_message
    d = out.result.details
    assert out.result.proof is None
    assert d["witness_length"] == len(d["witness"]) == len(d["witness_trace"]["steps"]) > 0
    assert d["witness_energy_exact"][0] <= d["witness_energy_exact"][1]
    assert d["witness_trace"]["claim"]["kind"] == "reached"
    # the simulator built from the files alone confirms it, and refutes it cut short
    from verifier.mission.energy_replay import build_energy_simulator

    two = Path(runs["pass"]["sat"].result.details["witness_trace"] and out.spec.options["mission"])
    sim = build_energy_simulator(AUV / "auv.wmod", AUV / "manager.toml", two, CONSUMPTION, battery=2.0,
                                 resolution=1.0, tolerance=0.1, margin="upper", monitor=False, environment="vehicle")
    wit = d["witness_trace"]
    assert sim.confirm(wit["steps"], wit["claim"], initial=wit["initial"])
    assert not sim.confirm(wit["steps"][:-1], wit["claim"], initial=wit["initial"])
    # the same length as the explicit engine's shortest realisable witness
    assert d["witness_length"] == runs["pass"]["explicit"].result.details["witness_length"]


def test_a_spurious_witness_is_unknown(runs):
    r = runs["spurious"]["sat"].result
    assert "realisable" in r.reason and r.details["witnesses_rechecked"] >= 1


def test_an_unreachable_goal_is_a_validated_ic3_certificate(runs, tmp_path):
    r = runs["unreachable"]["sat"].result
    assert r.details["certificate_validated"] is True and r.proof.kind == "invariant"
    path = Path(r.proof.certificate)
    v = validate_certificate(path)
    assert v.valid, v.message
    doc = json.loads(path.read_text())
    assert doc["property"]["kind"] == "mission-reachable" and doc["property"]["predicate"] == "goal == plan"
    assert doc["joint"]["via"] == "nominal"
    # another goal (true at the start) is not proved unreachable by this invariant
    doc["property"]["predicate"] = "goal == none"
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    assert not validate_certificate(bad).valid


def test_k_induction_alone_is_not_an_unreachable_verdict(tmp_path):
    out = _run(tmp_path, "sat", "2", "true", method="kind")
    assert out.verdict in ("unknown", "fail")
    if out.verdict == "fail":  # only with an IC3 invariant
        assert out.result.proof.kind == "invariant"
    else:
        assert out.result.proof is None
