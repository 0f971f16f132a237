"""The BDD engine against the explicit engine and the naive reference, on random models.

For every kind the two engines must give the same verdict, the same exact
state and transition counts (the BDD engine's are sat-counts), the same
number of bad states and counterexamples of the same (shortest) length; every
BDD counterexample is replayed by :func:`verifier.model.trace.check_counterexample`.
The variable ordering is drawn per example, so every heuristic is exercised.
Also: exact counting beyond 2**53 states, the orderings, the interaction
graph, and bounds (node limit, deadline, state limit) that give UNKNOWN.
"""

from __future__ import annotations

import pytest

pytest.importorskip("dd.cudd", reason="the BDD engine needs the optional 'dd' package")

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from verifier.bdd.encoding import ORDERINGS, Encoding, event_span, variable_order
from verifier.bdd.engine import check as bdd_check
from verifier.explicit.engine import check as explicit_check
from verifier.model.automaton import Automaton, ComponentKind, Event
from verifier.model.interaction import interaction_graph
from verifier.model.predicate import bind
from verifier.model.trace import check_counterexample
from verifier.problem import Bounds, Problem
from verifier.result import ProofKind, Verdict

import reference as ref
from strategies import models, predicates, render

SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
orders = st.sampled_from(ORDERINGS)

BAD_KEYS = ("blocking_states", "uncontrollable_states", "violating_states", "deadlock_states")


def _same(problem: Problem, order: str, predicate=None):
    e = explicit_check(problem, Bounds())
    b = bdd_check(problem, Bounds(), order=order)
    assert b.engine == "bdd" and b.counted
    assert b.verdict is e.verdict, (b.reason, e.reason)
    assert (b.states, b.transitions) == (e.states, e.transitions)
    for k in BAD_KEYS:
        if k in e.details:
            assert b.details.get(k) == e.details[k], k
    if b.verdict is Verdict.PASS and problem.kind != "reachable":
        assert b.proof is not None and b.proof.kind is ProofKind.FIXPOINT
    if e.counterexample is not None:
        assert b.counterexample is not None
        assert b.counterexample.kind == e.counterexample.kind
        assert len(b.counterexample.trace) == len(e.counterexample.trace)
        for k in BAD_KEYS:
            if k in e.counterexample.extra:
                assert b.counterexample.extra.get(k) == e.counterexample.extra[k], k
        ok = check_counterexample(b.counterexample, problem.components, predicate=predicate)
        assert ok, ok.message
    return b


@settings(max_examples=50, **SETTINGS)
@given(models(), orders)
def test_nonblocking_agrees_with_explicit_and_reference(m, order):
    b = _same(Problem("nonblocking", m.components), order)
    r = ref.sync_product([ref.from_automaton(a) for a in m.components])
    blocking = ref.blocking_states(r)
    assert b.states == len(r["states"]) and b.transitions == ref.n_transitions(r)
    if blocking:
        assert len(b.counterexample.trace) == ref.shortest(r, blocking)


@settings(max_examples=40, **SETTINGS)
@given(models(), orders)
def test_controllability_agrees_with_explicit(m, order):
    b = _same(Problem("controllable", m.plants, m.specs), order)
    if b.fails:
        assert b.counterexample.event and b.counterexample.component in {a.name for a in m.specs}


@settings(max_examples=30, **SETTINGS)
@given(models(), orders)
def test_deadlock_agrees_with_explicit(m, order):
    _same(Problem("deadlock", m.components), order)


@settings(max_examples=30, **SETTINGS)
@given(models(), orders)
def test_inclusion_agrees_with_explicit(m, order):
    _same(Problem("inclusion", m.plants, m.specs), order)


@st.composite
def model_and_predicate(draw):
    m = draw(models())
    return m, render(draw(predicates(m.components)), draw(st.integers(0, 1)))


@settings(max_examples=40, **SETTINGS)
@given(model_and_predicate(), orders)
def test_invariant_and_reachable_agree_with_explicit(mp, order):
    m, text = mp
    comps = m.components
    _same(Problem("invariant", comps, predicate=text), order, predicate=bind(text, comps))
    e = explicit_check(Problem("reachable", comps, predicate=text))
    b = bdd_check(Problem("reachable", comps, predicate=text), order=order)
    assert b.verdict is e.verdict
    if b.verdict is Verdict.PASS:
        assert len(b.counterexample.trace) == len(e.counterexample.trace)
        ok = check_counterexample(b.counterexample, comps, predicate=bind(f"not ({text})", comps))
        assert ok, ok.message
    else:
        assert (b.states, b.transitions) == (e.states, e.transitions)


@settings(max_examples=20, **SETTINGS)
@given(models(), orders)
def test_stop_early_gives_a_shortest_counterexample_and_partial_counts(m, order):
    p = Problem("controllable", m.plants, m.specs)
    e = explicit_check(p, Bounds(stop_early=True))
    b = bdd_check(p, Bounds(stop_early=True), order=order)
    assert b.verdict is e.verdict
    if b.fails:
        assert len(b.counterexample.trace) == len(e.counterexample.trace)
        assert check_counterexample(b.counterexample, p.components).ok


# -- encoding ---------------------------------------------------------------------------


def _counter(name, n, events=("t",)):
    evs = [Event(e) for e in events]
    states = [str(i) for i in range(n)]
    trans = [(str(i), e.name, str((i + 1) % n)) for i in range(n) for e in evs[:1]]
    return Automaton.from_transitions(name, ComponentKind.PLANT, evs, states, "0", trans)


def test_counts_are_exact_beyond_double_precision():
    # 24 independent counters of 5 states (codes 5..7 invalid): 5**24 ~ 6e16 > 2**53 reachable states
    comps = [_counter(f"C{i}", 5, (f"t{i}",)) for i in range(24)]
    r = bdd_check(Problem("nonblocking", comps))
    assert r.verdict is Verdict.PASS
    assert r.states == 5 ** 24 and r.states > 2 ** 53
    assert r.transitions == 24 * 5 ** 24


def test_orderings_are_permutations_and_force_is_never_worse_than_greedy():
    comps = [_counter(f"C{i}", 3, (f"s{i}", f"s{i + 1}")) for i in range(8)]
    comps = comps[::2] + comps[1::2]  # a chain written out of order
    for method in ORDERINGS:
        assert sorted(variable_order(comps, method)) == list(range(len(comps)))
    assert event_span(comps, variable_order(comps, "force")) <= event_span(comps, variable_order(comps, "greedy"))
    assert event_span(comps, variable_order(comps, "force")) < event_span(comps, variable_order(comps, "model"))
    with pytest.raises(ValueError, match="unknown variable ordering"):
        variable_order(comps, "random")


def test_interaction_graph_weights_are_shared_events():
    a = _counter("A", 2, ("x", "y", "z"))
    b = _counter("B", 2, ("y", "z"))
    c = _counter("C", 2, ("w",))
    g = interaction_graph([a, b, c])
    assert g["A"]["B"]["weight"] == 2 and g["A"]["B"]["events"] == ("y", "z")
    assert g.degree("C") == 0 and g.nodes["C"]["index"] == 2
    with pytest.raises(ValueError, match="two components"):
        interaction_graph([a, a])


def test_image_and_preimage_of_one_event():
    a = _counter("A", 3)
    enc = Encoding([a])
    ev = enc.events[0]
    s1 = enc.image(enc.initial, ev)
    assert enc.pick(s1) == (1,)
    assert enc.pick(enc.preimage(s1, ev)) == (0,)
    assert enc.count(enc.valid) == 3


# -- bounds -----------------------------------------------------------------------------


def test_node_limit_gives_unknown_never_fail():
    comps = [_counter(f"C{i}", 5, (f"t{i}", "sync")) for i in range(6)]
    r = bdd_check(Problem("nonblocking", comps), max_nodes=5)
    assert r.verdict is Verdict.UNKNOWN and "node limit" in r.reason and not r.counted


def test_state_limit_and_deadline_give_unknown():
    comps = [_counter(f"C{i}", 5, (f"t{i}",)) for i in range(6)]
    r = bdd_check(Problem("nonblocking", comps), Bounds(max_states=100))
    assert r.verdict is Verdict.UNKNOWN and "state limit" in r.reason
    r = bdd_check(Problem("nonblocking", comps), Bounds(timeout=1e-9))
    assert r.verdict is Verdict.UNKNOWN and "time limit" in r.reason


def _causal_reference(components, events):
    """The precedence-graph order of :func:`causal_order`, written transition by transition."""
    from collections import deque
    succ = {}
    for a in components:
        defined = a.delta >= 0
        for _, j, t in a.transitions():
            succ.setdefault(a.event_names[j], set()).update(
                a.event_names[k] for k in range(a.n_events) if defined[t, k])
    dist = {ev.name: 0 for ev in events
            if all(components[c].step(components[c].initial, ev.name) is not None for c in ev.participants)}
    queue = deque(dist)
    while queue:
        x = queue.popleft()
        for y in succ.get(x, ()):
            if y not in dist:
                dist[y] = dist[x] + 1
                queue.append(y)
    first = {ev.name: i for i, ev in enumerate(events)}
    return [ev.name for ev in sorted(events, key=lambda ev: (dist.get(ev.name, len(first) + 1), first[ev.name]))]


@settings(max_examples=60, **SETTINGS)
@given(models())
def test_the_causal_event_order_equals_its_transition_by_transition_definition(m):
    from verifier.bdd.encoding import causal_order
    enc = Encoding(m.components)
    assert [ev.name for ev in causal_order(m.components, enc.events)] == _causal_reference(m.components, enc.events)


@settings(max_examples=40, **SETTINGS)
@given(models())
def test_the_causal_order_of_the_live_events_equals_its_definition(m):
    """As the encoding calls it: events never enabled are left out, yet still edges of the graph."""
    from verifier.bdd.encoding import causal_order
    enc = Encoding(m.components)
    live = [ev for ev in enc.events if not ev.never]
    assert [ev.name for ev in enc.causal] == _causal_reference(m.components, live)
    assert [ev.name for ev in causal_order(m.components, live[::-1])] == _causal_reference(m.components, live[::-1])


@settings(max_examples=40, **SETTINGS)
@given(models())
def test_the_causal_order_with_sparse_precedence_rows_equals_its_definition(m):
    """Above ``DENSE_PRECEDENCE`` cells the precedence rows are sets: the same order."""
    from unittest import mock

    import verifier.bdd.encoding as encoding
    enc = Encoding(m.components)
    live = [ev for ev in enc.events if not ev.never]
    with mock.patch.object(encoding, "DENSE_PRECEDENCE", 0):
        got = [ev.name for ev in encoding.causal_order(m.components, live)]
    assert got == _causal_reference(m.components, live)
