"""Saturation against chaining, breadth-first search, the explicit engine and the naive reference.

The three fixpoint strategies of :mod:`verifier.bdd.engine` must compute the
same sets (compared as BDDs, so exactly): the reachable states, the states
that reach the marked ones inside them, and the fixpoints restricted to a
subset of the events (as synthesis uses for the uncontrollable closure).  The
reachable set is also compared state by state with the naive reference
product of ``tests/reference.py``, and the whole check (verdict, exact counts,
shortest counterexample length, replay) with the explicit engine under each
strategy.  Bounds under saturation give UNKNOWN as under the other strategies.
"""

from __future__ import annotations

import pytest

pytest.importorskip("dd.cudd", reason="the BDD engine needs the optional 'dd' package")

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from verifier.bdd.encoding import ORDERINGS, Encoding
from verifier.bdd.engine import FIXPOINTS, Run, Stopped, coreachable, least_fixpoint, reachable_states
from verifier.bdd.engine import check as bdd_check
from verifier.explicit.engine import check as explicit_check
from verifier.model.automaton import Automaton, ComponentKind, Event
from verifier.model.trace import check_counterexample
from verifier.problem import Bounds, Problem
from verifier.result import Verdict

import reference as ref
from strategies import models

SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _run(enc, fixpoint, bounds=Bounds()):
    return Run(enc, bounds, fixpoint=fixpoint)


@settings(max_examples=60, **SETTINGS)
@given(models(), st.sampled_from(ORDERINGS))
def test_the_three_strategies_compute_the_same_sets_as_the_reference(m, order):
    enc = Encoding(m.components, order=order)
    reach = {f: reachable_states(enc, _run(enc, f))[0] for f in FIXPOINTS}
    assert reach["saturation"] == reach["chaining"] == reach["bfs"]
    r = reach["saturation"]
    prod = ref.sync_product([ref.from_automaton(a) for a in m.components])
    names = {tuple(a.states[q] for a, q in zip(m.components, row)) for row in enc.states_array(r).tolist()}
    assert names == {tuple(s) for s in prod["states"]}
    co = {f: coreachable(enc, _run(enc, f), enc.marked, r) for f in FIXPOINTS}
    assert co["saturation"] == co["chaining"] == co["bfs"]
    co_names = {tuple(a.states[q] for a, q in zip(m.components, row))
                for row in enc.states_array(co["saturation"]).tolist()}
    assert co_names == {tuple(s) for s in ref.coreachable(prod)}


@settings(max_examples=40, **SETTINGS)
@given(models(), st.integers(0, 2**16))
def test_saturation_over_a_subset_of_events_inside_a_set_equals_chaining(m, seed):
    enc = Encoding(m.components)
    live = [ev for ev in enc.causal]
    subset = [ev for i, ev in enumerate(live) if (seed >> (i % 16)) & 1]
    reach = reachable_states(enc, _run(enc, "bfs"))[0]
    # a region that is not closed under anything: the reachable states minus those of one local state
    within = reach & ~enc.local_set(0, [seed % m.components[0].n_states])
    for step in (enc.image, enc.preimage):
        for start in (enc.initial, enc.marked & reach):
            out = {f: least_fixpoint(enc, _run(enc, f), start, step, within, "test", events=subset)[0]
                   for f in FIXPOINTS}
            assert out["saturation"] == out["chaining"] == out["bfs"]


@settings(max_examples=40, **SETTINGS)
@given(models(), st.sampled_from(FIXPOINTS), st.sampled_from(("nonblocking", "controllable", "deadlock")))
def test_every_strategy_agrees_with_the_explicit_engine(m, fixpoint, kind):
    if kind == "controllable":
        problem = Problem(kind, m.plants, m.specs)
    else:
        problem = Problem(kind, m.components)
    e = explicit_check(problem, Bounds())
    b = bdd_check(problem, Bounds(), fixpoint=fixpoint)
    assert b.verdict is e.verdict and b.counted
    assert (b.states, b.transitions) == (e.states, e.transitions)
    assert b.details["fixpoint"] == fixpoint
    if e.counterexample is not None:
        assert len(b.counterexample.trace) == len(e.counterexample.trace)  # shortest, whatever the strategy
        ok = check_counterexample(b.counterexample, problem.components)
        assert ok, ok.message


def _ring(n, k=3):
    """``n`` components of ``k`` states in a ring; component ``i`` hands a token to ``i + 1`` by ``h{i}``."""
    comps = []
    for i in range(n):
        get, put = Event(f"h{(i - 1) % n}"), Event(f"h{i}")
        states = [str(j) for j in range(k)]
        start = "1" if i == 0 else "0"
        trans = [("1", put.name, "0"), ("0", get.name, "1"), ("1", f"w{i}", "2"), ("2", f"w{i}", "1")]
        comps.append(Automaton.from_transitions(f"R{i}", ComponentKind.PLANT, [get, put, Event(f"w{i}")], states,
                                                start, trans, marked=["0", "1"]))
    return comps


def test_saturation_on_a_long_ring_needs_no_recursion_limit_and_counts_exactly():
    # 300 components: the recursion goes one level a component, deeper than Python's default limit allows
    comps = _ring(300)
    r = bdd_check(Problem("nonblocking", comps), Bounds(timeout=120))
    assert r.verdict is Verdict.PASS and r.details["fixpoint"] == "saturation"
    assert r.states == 300 * 2  # the token is at one component, which is in state 1 or 2
    assert r.transitions == 300 * 3  # in 1: pass or wait; in 2: wait back


def test_saturation_agrees_with_chaining_on_a_ring():
    comps = _ring(12)
    rs = [bdd_check(Problem("nonblocking", comps), fixpoint=f) for f in FIXPOINTS]
    assert {(r.verdict, r.states, r.transitions) for r in rs} == {(Verdict.PASS, 24, 36)}


def test_bounds_under_saturation_give_unknown():
    comps = _ring(30)
    r = bdd_check(Problem("nonblocking", comps), Bounds(timeout=1e-9))
    assert r.verdict is Verdict.UNKNOWN and "time limit" in r.reason and not r.counted
    r = bdd_check(Problem("nonblocking", comps), Bounds(max_states=10))
    assert r.verdict is Verdict.UNKNOWN and "state limit" in r.reason
    r = bdd_check(Problem("nonblocking", comps), max_nodes=5)
    assert r.verdict is Verdict.UNKNOWN and "node limit" in r.reason


def test_the_node_limit_stops_saturation_inside_the_recursion():
    enc = Encoding(_ring(30))
    run = Run(enc, Bounds(), max_nodes=1, fixpoint="saturation")
    run._last = -1e9  # the node count is checked at the first image, not half a second later
    with pytest.raises(Stopped, match="node limit"):
        reachable_states(enc, run)


def test_an_unknown_strategy_is_refused():
    enc = Encoding(_ring(3))
    with pytest.raises(ValueError, match="unknown fixpoint strategy 'dfs'"):
        Run(enc, Bounds(), fixpoint="dfs")


def test_the_deadline_covers_building_the_relations():
    r = bdd_check(Problem("nonblocking", _ring(30)), Bounds(timeout=1e-9))
    assert r.verdict is Verdict.UNKNOWN and "building the transition relations" in r.reason
