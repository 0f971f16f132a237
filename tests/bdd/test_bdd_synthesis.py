"""supC by BDDs against the explicit fixpoint: emptiness, state and transition counts, language.

On random models (seeded hypothesis) the BDD supervisor, enumerated into an
automaton, must have the explicit supervisor's figures and the same language
and marked language (:func:`verifier.explicit.language.check_equivalence`);
K's figures and flags must agree; the printed disabling conditions, evaluated by the
predicate language's own evaluator, must say "disabled" exactly where the explicit
supervisor lacks a transition the plants allow.  The AUV model (whose K is controllable and
nonblocking: supC = K, 326,592 states) takes about two seconds.
"""

from __future__ import annotations

import pytest

pytest.importorskip("dd.cudd", reason="the BDD engine needs the optional 'dd' package")

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from verifier.bdd.encoding import ORDERINGS  # noqa: E402
from verifier.bdd.synthesis import disabling_conditions, verify_conditions  # noqa: E402
from verifier.bdd.synthesis import supcon as bdd_supcon  # noqa: E402
from verifier.explicit.language import check_equivalence  # noqa: E402
from verifier.explicit.synthesis import supcon  # noqa: E402
from verifier.model.automaton import ComponentKind  # noqa: E402
from verifier.model.predicate import bind  # noqa: E402
from verifier.problem import Bounds  # noqa: E402

from strategies import models  # noqa: E402

SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@settings(max_examples=60, **SETTINGS)
@given(models(), st.sampled_from(ORDERINGS))
def test_bdd_supcon_equals_the_explicit_supcon(m, order):
    e = supcon(m.plants, m.specs, full_k=True)
    b = bdd_supcon(m.plants, m.specs, order=order)
    assert b.complete
    assert (b.k_states, b.k_transitions) == (e.k_states, e.k_transitions)
    assert (b.controllable, b.nonblocking) == (e.controllable, e.nonblocking)
    assert b.empty == (e.supervisor is None)
    if e.supervisor is None:
        assert b.states == 0
        with pytest.raises(ValueError, match="no supervisor"):
            b.to_automaton()
        return
    assert (b.states, b.transitions) == (e.states, e.transitions)
    sup = b.to_automaton("supC")
    assert sup.kind is ComponentKind.SUPERVISOR
    assert (sup.n_states, sup.n_transitions) == (e.states, e.transitions)
    assert sorted(sup.states) == sorted(e.supervisor.states)  # the same states of G || E, by name
    assert check_equivalence([sup], [e.supervisor.replace(name="explicit")]).holds


def test_a_bound_stops_synthesis_without_an_empty_supervisor():
    from test_bdd_engine import _counter

    comps = [_counter(f"C{i}", 5, (f"t{i}",)) for i in range(6)]
    r = bdd_supcon(comps[:3], comps[3:], Bounds(max_states=10))
    assert not r.complete and not r.empty and "state limit" in r.reason
    with pytest.raises(ValueError, match="state limit"):
        r.to_automaton()


def test_auv_supc_by_bdd(auv):
    b = bdd_supcon(auv.plants, auv.specifications)
    assert b.controllable and b.nonblocking
    assert (b.states, b.transitions) == (326_592, 4_356_936)
    assert (b.k_states, b.k_transitions) == (326_592, 4_356_936)


@settings(max_examples=50, **SETTINGS)
@given(models(), st.sampled_from(ORDERINGS), st.sampled_from([("plants", True), ("plants", False), ("loop", True)]))
def test_disabling_conditions_are_exact_where_the_plant_enables_the_event(m, order, mode):
    """On every closed-loop state of the explicit supC where the plants (care "plants") or all the
    components with the event (care "loop") enable a controllable event, the printed predicate says
    "disabled" exactly when the explicit supervisor has no such transition; and the symbolic check
    of the guarded closed loop holds."""
    care, simplify = mode
    e = supcon(m.plants, m.specs)
    if e.supervisor is None:
        return
    b = bdd_supcon(m.plants, m.specs, order=order)
    conds = {d.event: d for d in disabling_conditions(b, care=care, simplify=simplify)}
    assert verify_conditions(b, list(conds.values())).holds
    comps = m.components
    plant_names = {a.name for a in m.plants}
    bound = {ev: bind(d.predicate, comps) for ev, d in conds.items() if d.predicate is not None}
    for d in conds.values():
        assert d.plant_only == (set(d.components) <= plant_names)
        assert d.states > 0
    sup = e.supervisor
    events = {ev.name: ev for a in comps for ev in a.events}
    for i, name in enumerate(sup.states):
        local = name.split(".")
        state = {a.name: q for a, q in zip(comps, local)}
        marked = {a.name: bool(a.marked[a.state_index(q)]) for a, q in zip(comps, local)}
        for ev in events.values():
            if not ev.controllable:
                continue
            plant_enables = all(a.step(a.state_index(q), ev.name) is not None
                                for a, q in zip(m.plants if care == "plants" else comps, local)
                                if a.has_event(ev.name))
            if not plant_enables:
                continue
            disabled = sup.step(i, ev.name) is None
            if ev.name in bound:
                said = bound[ev.name].names(state, marked)
            elif ev.name in conds:  # too many paths to print: the BDD itself
                enc = b.encoding
                said = conds[ev.name].condition & enc.state([a.state_index(q) for a, q in zip(comps, local)]) != enc.false
            else:
                said = False
            assert said == disabled, (ev.name, name, conds.get(ev.name))


@settings(max_examples=40, **SETTINGS)
@given(models())
def test_a_wrong_guard_fails_the_closed_loop_check(m):
    """Dropping one event's condition (never disabled) or disabling it everywhere changes the closed loop:
    the check must say so (it is not a check that cannot fail)."""
    from dataclasses import replace

    b = bdd_supcon(m.plants, m.specs)
    if b.states_set is None:
        return
    conds = disabling_conditions(b)
    assert verify_conditions(b, conds).holds
    for i, d in enumerate(conds):
        dropped = conds[:i] + conds[i + 1:]
        assert verify_conditions(b, dropped).holds is False
        everywhere = conds[:i] + [replace(d, condition=b.encoding.true)] + conds[i + 1:]
        # disabling the event everywhere is wrong unless the supC never takes it
        takes = b.states_set & b.encoding.preimage(b.states_set, b.encoding.events[b.encoding.event_index[d.event]])
        assert verify_conditions(b, everywhere).holds is (takes == b.encoding.false)


@pytest.mark.slow
def test_auv_conditions_are_smaller_and_mostly_over_plants(auv):
    """The AUV's supC is K: every condition is the specifications' own disabling, and all but two can
    be said over plant states only.  With the specifications in the loop (CIF's care set) no guard is left."""
    b = bdd_supcon(auv.plants, auv.specifications)
    old = disabling_conditions(b, simplify=False)
    new = disabling_conditions(b)
    assert len(old) == len(new) == 11
    assert sum(d.plant_only for d in old) == 0 and sum(d.plant_only for d in new) == 9
    assert sum(len(d.predicate) for d in new) < 0.8 * sum(len(d.predicate) for d in old)
    assert sum(len(d.components) for d in new) < sum(len(d.components) for d in old)
    assert verify_conditions(b, new).holds
    assert disabling_conditions(b, care="loop") == []
