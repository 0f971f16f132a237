"""The replanner inside the joint system (verifier.mission.replan, verifier.checks.mission_replan)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from verifier.checks.mission import check_mission
from verifier.formats.io import load_model
from verifier.formats.properties import CheckSpec, load_properties
from verifier.mission.energy import load_energy
from verifier.mission.replan import ReplanSystem, explore_replan
from verifier.mission.setup import prepare

ROOT = Path(__file__).resolve().parents[2]
AUV = ROOT / "models" / "auv"
MISSION = AUV / "missions" / "chapter7.txt"
CONSUMPTION = AUV / "missions" / "consumption.toml"


def _cli(battery, phase, done):
    cmd = [sys.executable, "-m", "verifier", "plan", str(MISSION), "--battery", repr(battery), "--from", f"{phase}.end",
           "--consumption", str(CONSUMPTION), "--json"]
    cmd += ["--done", ",".join(map(str, done))] if done else ["--done", ""]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    assert out.returncode in (0, 1), out.stderr  # 1: not even the way home fits
    return tuple(json.loads(out.stdout)["order"])


RES = 0.25


@pytest.fixture(scope="module")
def explored():
    spec = CheckSpec("t", "energy-safe", (AUV / "auv.wmod").resolve(),
                     {"policy": str(AUV / "manager.toml"), "mission": str(MISSION), "environment": "vehicle"})
    setup, _ = prepare(spec, load_model(spec.model), explore=False)
    energy = load_energy(CONSUMPTION, battery=14.7, resolution=RES, tolerance=0.1)
    system = ReplanSystem(setup.mission, setup.policy, setup.cl, setup.cl, energy, order=setup.order, monitor=True)
    return system, explore_replan(system)


@pytest.mark.slow
def test_every_decision_in_the_joint_system_equals_the_command(explored):
    system, g = explored
    src_k = g.state_k[g.src]
    pend = np.full(g.n_transitions, -1, dtype=np.int64)
    for v in system.variants:
        sel = np.flatnonzero(src_k == v.index)
        pend[sel] = v.phase_end[g.state_m[g.src[sel]], g.ev[sel]]
    # no replan anywhere but at a phase end
    assert np.all(g.state_k[g.src][pend < 0] == g.state_k[g.dst][pend < 0])
    seen = {}
    for eid in np.flatnonzero(pend >= 0).tolist():
        s, t = int(g.src[eid]), int(g.dst[eid])
        v, vt = system.variants[int(g.state_k[s])], system.variants[int(g.state_k[t])]
        lev = int(g.state_l[t])
        if lev < 0 or not vt.follows[int(g.state_m[t])]:
            continue
        ph = int(pend[eid])
        i = v.order.index(ph)
        seen.setdefault((v.order[:i], ph, lev), set()).add(vt.order)
    assert seen, "no phase end reached"
    assert any(next(iter(o)) != system.variants[0].order for o in seen.values()), "no replan"
    for (done, ph, lev), orders in seen.items():
        assert len(orders) == 1  # a decision depends on (done, phase, reading) only
        expect = done + (ph,) + _cli(system.energy.gauge(lev), ph, done)
        assert orders == {expect}, (done, ph, lev)


@pytest.mark.slow
def test_scenario_iii_replan_is_reached(explored):
    """11.5 units at the end of phase 1 drop phases 2 and 5: F1 -> F4 -> F3, as in the thesis."""
    system, g = explored
    orders = {system.variants[int(k)].order for k in np.unique(g.state_k)}
    assert (1, 4, 3) in orders
    assert system.decision_order(system.initial, 1, int(11.5 / RES)) == (1, 4, 3)


@pytest.mark.slow
def test_counterexamples_are_realizable_and_show_each_replan():
    out = check_mission(AUV / "auv.wmod", AUV / "manager.toml", MISSION, "energy-safe", battery="14.7",
                        consumption=str(CONSUMPTION), resolution=str(RES), tolerance="0.1", margin="upper",
                        monitor="true", environment="vehicle")
    r = out.result
    assert out.error is None and r.verdict.value == "fail", (out.error, r and r.reason)
    cx = r.counterexample
    assert cx.extra["automata_replay"] == "ok"
    lo, hi = cx.extra["energy_exact"]
    assert lo < 7.6  # below the way home from the approach to F4 plus the reserve
    assert [(x["old"], x["new"]) for x in cx.extra["replans"]] == [([1, 2, 5, 4, 3], [1, 4, 3])]
    assert "battery" in cx.trace.components and "manager.plan" in cx.trace.components
    assert out.replayed is True and out.replay_message.startswith("confirmed"), out.replay_message


def test_battery_kinds_are_registered():
    from verifier.formats.properties import KINDS

    assert {"energy-safe", "replan-feasible"} <= set(KINDS)
    assert {"battery", "consumption", "resolution", "tolerance", "margin"} <= KINDS["energy-safe"]


def test_the_replan_property_file_loads():
    pf = load_properties(ROOT / "properties" / "auv-mission-replan.toml")
    assert {c.kind for c in pf.checks} >= {"energy-safe", "replan-feasible", "mission-nonblocking"}


def test_sat_says_not_implemented():
    for kind, engine in (("no-stall", "sat"),):  # mission-reachable: tests/mission/test_energy_reachable_sat.py
        out = check_mission(AUV / "auv.wmod", AUV / "manager.toml", MISSION, kind, engine=engine, battery="14.7",
                            consumption=str(CONSUMPTION))
        assert out.error is not None and "not implemented" in out.error
