"""The reference replay with battery and replanning (verifier.mission.energy_replay) against the joint system.

The checker (verifier.mission.replan: numpy tables, precomputed decisions) and the simulator (its own battery
counter, whereabouts, monitor and planner calls) must agree on every transition; a tampered trace (battery,
replanner decision, claim) must be refuted.
"""

from __future__ import annotations

import json
import random
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from verifier.checks.mission import check_mission
from verifier.checks.mission_replan import (battery_counterexample, battery_simulator, trace_components,
                                            trace_row)
from verifier.formats.io import load_model
from verifier.formats.properties import CheckSpec
from verifier.mission.energy import load_energy
from verifier.mission.energy_replay import plan_label
from verifier.mission.replan import ReplanSystem, explore_replan
from verifier.mission.setup import DEFAULT_NOMINAL, prepare
from verifier.resources import Limits

ROOT = Path(__file__).resolve().parents[2]
AUV = ROOT / "models" / "auv"
FIG63 = AUV / "missions" / "fig6_3.txt"
CONSUMPTION = AUV / "missions" / "consumption.toml"


def _system(battery, *, resolution=1.0, tolerance=0.1, monitor=False, margin="nominal", max_states=12_000):
    spec = CheckSpec("t", "energy-safe", (AUV / "auv.wmod").resolve(),
                     {"policy": str(AUV / "manager.toml"), "mission": str(FIG63), "environment": "vehicle"})
    setup, _ = prepare(spec, load_model(spec.model), explore=False)
    energy = load_energy(CONSUMPTION, battery=battery, resolution=resolution, tolerance=tolerance)
    system = ReplanSystem(setup.mission, setup.policy, setup.cl, setup.cl, energy, order=setup.order, monitor=monitor,
                          margin=margin)
    g = explore_replan(system, limits=Limits(max_states=max_states))
    return setup, system, g


@pytest.fixture(scope="module")
def replanning():
    """fig6_3 with 8 units: the replanner drops phase 3 at the end of phase 4 (a prefix of the joint system)."""
    return _system(8.0)


@pytest.fixture(scope="module")
def monitored():
    return _system(9.0, monitor=True, margin="upper", max_states=None)


def _steps(cex):
    tr = cex.trace
    return [{"event": s.event, "issuer": s.issuer, "states": dict(zip(tr.components, s.states))} for s in tr.steps], \
        dict(zip(tr.components, tr.initial))


def _trace(setup, system, g, s, claim=None):
    cex, _exact, bad = battery_counterexample("energy", setup, system, g, s, "", claim or {"kind": "energy-unsafe"})
    assert bad is None
    return cex


def _settled(g) -> np.ndarray:
    """States whose every successor was explored (all but the last layers of a stopped search)."""
    return np.arange(g.layer_starts[-3] if not g.complete else g.n_states)


def _replanned(system, g):
    return np.flatnonzero(g.state_k != system.initial)


def test_the_prefix_holds_replans(replanning):
    _setup, system, g = replanning
    assert _replanned(system, g).size > 0
    assert len({tuple(v.order) for v in system.variants}) >= 2


def _successors_agree(setup, system, g, states):
    sim = battery_simulator(setup, system, DEFAULT_NOMINAL)
    comps = trace_components(system)
    fwd_ptr, fwd = g.forward
    for s in states:
        steps, initial = _steps(_trace(setup, system, g, int(s)))
        visited, _exact = sim.replay_steps(steps, initial, realisable=False)
        x = visited[-1]
        got = Counter((e, tuple(sim.fields_of(y)[c] for c in comps)) for e, y in sim.successors(x))
        eids = fwd[fwd_ptr[s]:fwd_ptr[s + 1]]
        want = Counter((system.cl.event_names[int(g.ev[i])], trace_row(system, g, int(g.dst[i]))) for i in eids)
        # the simulator writes the battery with its own rounding: compare the figures
        assert _norm(got) == _norm(want), int(s)


def _norm(c: Counter) -> Counter:
    out = Counter()
    for (e, row), n in c.items():
        out[(e, tuple(_round(v) for v in row))] += n
    return out


def _round(v: str) -> str:
    if v.startswith("[") and v.endswith("]"):
        return "[" + ", ".join(f"{float(t):.6f}" for t in v[1:-1].split(",")) + "]"
    return v


def test_simulator_successors_equal_the_joint_graph_at_replans(replanning):
    """At every replan target and its predecessor, and at a seeded sample of settled states, the simulator's
    successors (event, automata, mode, plan, battery, whereabouts) are exactly the joint graph's edges."""
    setup, system, g = replanning
    settled = _settled(g)
    rp = g.replans()
    around = np.unique(np.concatenate([g.src[rp], g.dst[rp]]))
    around = around[np.isin(around, settled)]
    rng = random.Random(16)
    sample = sorted(set(rng.sample(range(settled.size), min(60, settled.size))) | set(around[:40].tolist()))
    _successors_agree(setup, system, g, sample)


def test_simulator_successors_equal_the_joint_graph_with_the_monitor(monitored):
    setup, system, g = monitored
    assert g.complete
    rng = random.Random(7)
    sample = sorted(rng.sample(range(g.n_states), min(80, g.n_states)))
    _successors_agree(setup, system, g, sample)


def test_every_replan_trace_replays(replanning):
    setup, system, g = replanning
    sim = battery_simulator(setup, system, DEFAULT_NOMINAL)
    targets = _replanned(system, g)
    rng = random.Random(3)
    for s in sorted(rng.sample(targets.tolist(), min(30, targets.size))):
        steps, initial = _steps(_trace(setup, system, g, s))
        visited, exact = sim.replay_steps(steps, initial, realisable=False)
        assert visited[-1].order == system.variants[int(g.state_k[s])].order
        assert len(exact) == len(steps) + 1


def _replan_trace(setup, system, g):
    """The shortest trace whose last step is a replan to another plan."""
    s = int(g.dst[g.replans()].min())
    return s, _trace(setup, system, g, s, {"kind": "infeasible-plan", "allowed": None})


def test_a_wrong_battery_level_is_refuted(replanning):
    setup, system, g = replanning
    sim = battery_simulator(setup, system, DEFAULT_NOMINAL)
    _s, cex = _replan_trace(setup, system, g)
    steps, initial = _steps(cex)
    charged = [i for i in range(1, len(steps)) if steps[i]["states"]["battery"] != steps[i - 1]["states"]["battery"]]
    assert charged
    i = charged[0]
    lo, hi = (float(t) for t in steps[i]["states"]["battery"].strip("[]").split(","))
    for bad in (f"[{lo + 1:g}, {hi:g}]", f"[{lo:g}, {hi - 1:g}]", "exhausted"):
        tampered = [dict(st, states=dict(st["states"])) for st in steps]
        tampered[i]["states"]["battery"] = bad
        conf = sim.confirm(tampered, {"kind": "energy-unsafe"}, initial=initial)
        assert not conf and "battery" in conf.message, (bad, conf.message)
    # an initial charge other than the check's
    conf = sim.confirm(steps, {"kind": "energy-unsafe"}, initial=dict(initial, battery="[9, 9]"))
    assert not conf and "initial state" in conf.message


def test_a_wrong_replan_decision_is_refuted(replanning):
    setup, system, g = replanning
    sim = battery_simulator(setup, system, DEFAULT_NOMINAL)
    s, cex = _replan_trace(setup, system, g)
    steps, initial = _steps(cex)
    old = steps[-2]["states"]["manager.plan"]
    new = steps[-1]["states"]["manager.plan"]
    assert old != new
    others = {plan_label(v.order) for v in system.variants} - {new}
    for wrong in sorted(others) + [plan_label((4, 3, 2, 1))]:
        tampered = [dict(st, states=dict(st["states"])) for st in steps]
        tampered[-1]["states"]["manager.plan"] = wrong
        conf = sim.confirm(tampered, {"kind": "energy-unsafe"}, initial=initial)
        assert not conf and "manager.plan" in conf.message, (wrong, conf.message)
    # the same decision with the battery not tightened to the gauge readings that choose it
    tampered = [dict(st, states=dict(st["states"])) for st in steps]
    tampered[-1]["states"]["battery"] = steps[-2]["states"]["battery"]
    conf = sim.confirm(tampered, {"kind": "energy-unsafe"}, initial=initial)
    assert not conf or steps[-1]["states"]["battery"] == steps[-2]["states"]["battery"]


def test_claims_are_checked_not_assumed(replanning):
    setup, system, g = replanning
    sim = battery_simulator(setup, system, DEFAULT_NOMINAL)
    s, cex = _replan_trace(setup, system, g)
    steps, initial = _steps(cex)
    # early in the mission the battery is plenty: not energy-unsafe
    conf = sim.confirm(steps[:3], {"kind": "energy-unsafe"}, initial=initial)
    assert not conf and "not below" in conf.message
    # a step that is no change of plan is no infeasible choice
    conf = sim.confirm(steps[:-1], {"kind": "infeasible-plan", "allowed": None}, initial=initial)
    assert not conf and "not a change of plan" in conf.message
    # from the start a goal is reachable with nominal events: not blocking
    nominal = [e.name for e, ok in zip(setup.cl.events, setup.event_mask(DEFAULT_NOMINAL)) if ok]
    conf = sim.confirm(steps[:1], {"kind": "blocking", "goal": "goal != none", "allowed": nominal}, initial=initial)
    assert not conf and "reachable" in conf.message
    conf = sim.confirm(steps, {"kind": "invariant", "predicate": "true"}, initial=initial)
    assert not conf


def test_events_the_monitor_forbids_are_refuted(monitored):
    """A trace whose vehicle ignores the battery monitor (another event where wrn_btr is forced) is refuted."""
    setup, system, g = monitored
    sim = battery_simulator(setup, system, DEFAULT_NOMINAL)
    warn = system.cl.event_names.index("wrn_btr")
    eids = np.flatnonzero(g.ev == warn)
    assert eids.size
    forced = None
    for eid in eids.tolist():
        src = int(g.src[eid])
        v = system.variants[int(g.state_k[src])]
        if g.state_l[src] < v.warn[int(g.state_w[src])]:
            forced = src
            break
    assert forced is not None
    steps, initial = _steps(_trace(setup, system, g, forced))
    visited, _ = sim.replay_steps(steps, initial, realisable=False)
    x = visited[-1]
    assert {e for e, _ in sim.successors(x)} == {"wrn_btr"}
    other = next(e for e in sim.base.uncontrollable if e != "wrn_btr" and sim.base.plant_enabled(x.sim.q, e))
    assert "monitor" in sim.possible(x, other)


def test_check_outcomes_are_replayed():
    for kind in ("energy-safe", "mission-nonblocking"):
        out = check_mission(AUV / "auv.wmod", AUV / "manager.toml", FIG63, kind, battery="4", resolution="1.0",
                            tolerance="0.1", monitor="true", consumption=str(CONSUMPTION), environment="vehicle")
        assert out.verdict == "fail" and out.error is None, (kind, out.error)
        assert out.replayed is True and out.replay_message.startswith("confirmed"), out.replay_message


def test_a_refuted_counterexample_is_an_internal_error(monkeypatch):
    """The runner turns a simulator refutation into an error (the check cannot fail on evidence it cannot show)."""
    from verifier.mission import energy_replay

    # a simulator that thinks the way home costs nothing cannot confirm the energy claim
    monkeypatch.setattr(energy_replay.EnergySimulator, "home_energy", lambda self, where, tasks: 0.0)
    out = check_mission(AUV / "auv.wmod", AUV / "manager.toml", FIG63, "energy-safe", battery="4", resolution="1.0",
                        tolerance="0.1", monitor="true", consumption=str(CONSUMPTION), environment="vehicle")
    assert out.error is not None and "refuted" in out.error and out.replayed is False



@pytest.mark.slow
def test_every_counterexample_of_the_shipped_property_file_replays(tmp_path):
    """``properties/auv-mission-replan.toml``: every failing check's trace is confirmed by the simulator."""
    out = tmp_path / "replan.json"
    run = subprocess.run([sys.executable, "-m", "verifier", "check", "properties/auv-mission-replan.toml", "-q",
                          "--json-out", str(out)], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode in (1, 3), run.stderr
    checks = json.loads(out.read_text())["checks"]
    failed = [c for c in checks if c["verdict"] == "fail"]
    assert len(failed) >= 6
    assert not [c for c in checks if c["verdict"] == "error"]
    for c in failed:
        assert c["counterexample"]["replayed"] is True, (c["name"], c["counterexample"].get("replay_message"))
    assert any(c["counterexample"]["replans"] for c in failed)


# ---------------------------------------------------------------- nominal-completion and no-stall with a battery


def _enumerate(sim):
    """Every reachable state of the simulator's own semantics (plain BFS) and its edges."""
    x0 = sim.initial()
    ids, states, edges = {x0: 0}, [x0], []
    i = 0
    while i < len(states):
        x = states[i]
        for e, y in sim.successors(x):
            if y not in ids:
                ids[y] = len(states)
                states.append(y)
            edges.append((i, ids[y], e))
        i += 1
    return states, edges


def _coreach(n, edges, targets, ok):
    pre = [[] for _ in range(n)]
    for a, b, e in edges:
        if ok(e):
            pre[b].append(a)
    seen = set(targets)
    stack = list(seen)
    while stack:
        b = stack.pop()
        for a in pre[b]:
            if a not in seen:
                seen.add(a)
                stack.append(a)
    return seen


def _reach(n, edges, ok):
    nxt = [[] for _ in range(n)]
    for a, b, e in edges:
        if ok(e):
            nxt[a].append(b)
    seen, stack = {0}, [0]
    while stack:
        a = stack.pop()
        for b in nxt[a]:
            if b not in seen:
                seen.add(b)
                stack.append(b)
    return seen


def _cycle_edges(edges, nodes, ok, ctrl):
    """Manager edges inside a strongly connected component of ``nodes`` (plain Kosaraju)."""
    sub = [(a, b, e) for a, b, e in edges if ok(e) and a in nodes and b in nodes]
    fwd, rev = {}, {}
    for a, b, _e in sub:
        fwd.setdefault(a, []).append(b)
        rev.setdefault(b, []).append(a)
    order, seen = [], set()
    for s in nodes:
        if s in seen:
            continue
        seen.add(s)
        stack = [(s, iter(fwd.get(s, ())))]
        while stack:
            v, it = stack[-1]
            w = next(it, None)
            if w is None:
                stack.pop()
                order.append(v)
            elif w not in seen:
                seen.add(w)
                stack.append((w, iter(fwd.get(w, ()))))
    comp = {}
    for s in reversed(order):
        if s in comp:
            continue
        comp[s] = s
        stack = [s]
        while stack:
            v = stack.pop()
            for w in rev.get(v, ()):
                if w not in comp:
                    comp[w] = s
                    stack.append(w)
    return sum(1 for a, b, e in sub if ctrl(e) and comp[a] == comp[b])


def _checked_system(policy, opts):
    """The setup, ReplanSystem and graph a check with ``opts`` runs on (the runner's cache), and its simulator."""
    from verifier.checks.mission_replan import replan_system
    from verifier.checks.outcome import Context

    spec = CheckSpec("t", "energy-safe", (AUV / "auv.wmod").resolve(),
                     {"policy": str(AUV / policy), "mission": str(FIG63), **{k: [v] for k, v in opts.items()}})
    setup, system, g, _ = replan_system(spec, load_model(spec.model), Context())
    return setup, system, g, battery_simulator(setup, system, DEFAULT_NOMINAL)


@pytest.mark.parametrize("policy,battery", [("manager.toml", "4"), ("manager-thesis.toml", "4"),
                                            pytest.param("manager-thesis.toml", "9", marks=pytest.mark.slow)])
def test_completion_and_stall_with_a_battery_against_the_simulator(policy, battery):
    """nominal-completion (from the initial state and from every reachable one) and no-stall with a battery: the
    states, blocking states, manager edges on cycles and stalled states equal a plain enumeration of the
    simulator's own semantics."""
    opts = dict(battery=battery, resolution="1.0", tolerance="0.1", monitor="true", consumption=str(CONSUMPTION),
                environment="vehicle")
    outs = {}
    for kind, extra in (("nominal-completion", {}), ("nominal-completion", {"from": "reachable"}), ("no-stall", {})):
        outs[kind, tuple(extra)] = out = check_mission(AUV / "auv.wmod", AUV / policy, FIG63, kind, **opts, **extra)
        assert out.error is None and out.result is not None, out.error
        if out.verdict == "fail":
            assert out.replayed is True, out.replay_message
    # the simulator's own state space
    setup, system, g, sim = _checked_system(policy, opts)
    states, edges = _enumerate(sim)
    n = len(states)
    nominal = set(sim.base.nominal)
    ctrl = sim.base.kind
    ok = lambda e: ctrl[e] or e in nominal  # noqa: E731
    goal = {i for i, x in enumerate(states) if x.sim.goal is not None}
    comp = outs["nominal-completion", ("from",)]
    assert comp.result.states == n == g.n_states
    blocking = set(range(n)) - _coreach(n, edges, goal, ok)
    assert comp.result.details["blocking_states"] == len(blocking)
    assert comp.result.details["cycle_manager_edges"] == _cycle_edges(edges, set(range(n)) - goal, ok,
                                                                      lambda e: ctrl[e])
    region = _reach(n, edges, ok)
    init = outs["nominal-completion", ()]
    assert init.result.states == len(region)
    assert init.result.details["blocking_states"] == len(region - _coreach(n, [x for x in edges if x[0] in region
                                                                              and x[1] in region], goal & region, ok))
    stalled = 0
    for x in states:
        if x.dead or x.sim.goal is not None or not sim.follows[x.sim.mode]:
            continue
        v = sim.sim(x.order)
        r = v.ref(x.sim.cursor)
        if r is not None and r[1] and v.disablers(x.sim.q, r[0]):
            stalled += 1
    stall = outs["no-stall", ()]
    assert stall.result.details["stalled_states"] == stalled
    assert (stall.verdict == "fail") == (stalled > 0)


def test_a_cycle_with_a_battery_is_replayed_and_a_broken_one_refuted():
    """Under every fault (assume = *) the corrected policy can loop on position faults at the surface (no charge on
    the loop); the blocking traces of that check are not realisable at resolution 1.0, the cycle decides it."""
    opts = dict(battery="9", resolution="1.0", tolerance="0.1", monitor="true", consumption=str(CONSUMPTION),
                environment="vehicle")
    out = check_mission(AUV / "auv.wmod", AUV / "manager.toml", FIG63, "nominal-completion", assume=["*"],
                        **{"from": "reachable"}, **opts)
    assert out.verdict == "fail" and out.error is None, (out.error, out.result.reason)
    cex = out.result.counterexample
    claim = cex.extra["claim"]
    assert claim["kind"] == "cycle" and out.replayed is True, out.replay_message
    _setup, _system, _g, sim = _checked_system("manager.toml", opts)
    steps, initial = _steps(cex)
    assert sim.confirm(steps, claim, initial=initial)
    conf = sim.confirm(steps[:-1], claim, initial=initial)
    assert not conf and "does not return" in conf.message
    conf = sim.confirm(steps, {**claim, "goal": "true"}, initial=initial)
    assert not conf and "goal" in conf.message
    conf = sim.confirm(steps, {**claim, "allowed": ["in_h2o"], "restricted_from": 0}, initial=initial)
    assert not conf and "outside the environment assumption" in conf.message


def _event_by_event(sim, x, allowed=None, same_plan=False):
    """The successors as :meth:`possible` and :meth:`after` give them event by event (the memo-free definition)."""
    if x.dead or x.sim.goal is not None:
        return []
    v = sim.sim(x.order)
    out = []
    for e in v.controllable + v.uncontrollable:
        if not v.kind[e] and allowed is not None and e not in allowed:
            continue
        if sim.possible(x, e) is None:
            out.extend((e, y) for y in sim.after(x, e) if not same_plan or y.order == x.order)
    return out


def _memo_agrees(sim, limit):
    """Breadth-first over the first ``limit`` states: memoised successors equal the definition (every event, the
    nominal ones, the same plan); the number of states and of changes of plan seen."""
    nominal = sim.base.nominal
    seen = {sim.initial()}
    todo = [sim.initial()]
    replans = 0
    while todo and len(seen) < limit:
        x = todo.pop(0)
        got = sim.successors(x)
        assert got == _event_by_event(sim, x)
        assert sim.successors(x, nominal) == _event_by_event(sim, x, nominal)
        assert sim.successors(x, same_plan=True) == _event_by_event(sim, x, same_plan=True)
        for _e, y in got:
            replans += y.order != x.order
            if y not in seen:
                seen.add(y)
                todo.append(y)
    return len(seen), replans


@pytest.mark.parametrize("memo", [None, 7])
def test_memoised_successors_equal_the_event_by_event_definition(monitored, monkeypatch, memo):
    """EnergySimulator.successors (battery-free part memoised, event bit sets) equals possible + after on the first
    400 states the simulator reaches with the monitor; with a memo of 7 entries too (emptied over and over)."""
    from verifier.mission import energy_replay

    if memo is not None:
        monkeypatch.setattr(energy_replay, "MOVES_MEMO", memo)
    setup, system, _g = monitored
    n, _ = _memo_agrees(battery_simulator(setup, system, DEFAULT_NOMINAL), 400)
    assert n >= 400


@pytest.mark.slow
@pytest.mark.parametrize("memo", [None, 7])
def test_memoised_successors_equal_the_definition_across_replans(replanning, monkeypatch, memo):
    """The same on 8 units without the monitor, breadth-first until past the replanner's changes of plan."""
    from verifier.mission import energy_replay

    if memo is not None:
        monkeypatch.setattr(energy_replay, "MOVES_MEMO", memo)
    setup, system, _g = replanning
    n, replans = _memo_agrees(battery_simulator(setup, system, DEFAULT_NOMINAL), 6_000)
    assert n >= 6_000 and replans > 0
