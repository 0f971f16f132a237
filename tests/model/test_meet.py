"""The explicit meet-in-the-middle settlement of livelock claims (:func:`verifier.model.meet.marked_reachable`).

Against the naive reference (from a random state of a random product, reachable or not, a
marked state is reachable exactly when the reference's product started there has one), and
against the BDD settlement when the optional ``dd`` package is there; each of the three ways
to decide; the bounds give ``None``, never an answer.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from verifier.model.meet import marked_reachable, marked_reachable_local

import reference as ref
from small_models import chain
from strategies import models

SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _reference(components, state) -> bool:
    started = [ref.from_automaton(a.replace(initial=q)) for a, q in zip(components, state)]
    return bool(ref.sync_product(started)["marked"])


@settings(max_examples=80, **SETTINGS)
@given(models(), st.data())
def test_equals_the_reference_from_any_state(model, data):
    comps = model.components
    state = tuple(data.draw(st.integers(0, a.n_states - 1), label=a.name) for a in comps)
    m = marked_reachable(comps, state)
    assert m.reachable is _reference(comps, state), m.reason
    assert m.direction in ("meet", "forward", "backward")


@settings(max_examples=30, **SETTINGS)
@given(models(), st.data())
def test_equals_the_bdd_settlement(model, data):
    settle = pytest.importorskip("verifier.bdd.settle")
    comps = model.components
    state = tuple(data.draw(st.integers(0, a.n_states - 1), label=a.name) for a in comps)
    assert marked_reachable(comps, state).reachable is settle.marked_reachable(comps, state).reachable


@settings(max_examples=80, **SETTINGS)
@given(models(plants=(2, 4), specs=(1, 3)), st.data())
def test_the_local_search_equals_the_reference(model, data):
    """Subsystems may confirm, never refute: the answer is the product's whatever ring decides."""
    comps = model.components
    state = tuple(data.draw(st.integers(0, a.n_states - 1), label=a.name) for a in comps)
    m = marked_reachable_local(comps, state)
    assert m.reachable is _reference(comps, state), m.reason


def test_a_subsystem_confirms_a_claim_on_a_grown_line():
    """The blocking transfer line grown to N = 20 (about 10^20 states): from a livelock state the
    whole-product searches run out of states, the subsystem around the unmarked buffer decides."""
    from verifier.formats.wmod import read_wmod
    from verifier.model.trace import replay
    from verifier.result import Step, Trace

    from conftest import ROOT

    comps = list(read_wmod(ROOT / "models" / "waters" / "transfer_line" / "tline_1_block.wmod",
                           params={"N": 20}).components)
    names = tuple(a.name for a in comps)
    trace = Trace(names, tuple(a.states[a.initial] for a in comps), (Step("tu_load[0]", ()), Step("tu_accept[0]", ())))
    end = replay(trace, comps)
    assert marked_reachable(comps, end, max_states=20_000).reachable is None
    m = marked_reachable_local(comps, end, max_states=20_000)
    assert m.reachable is False and "subsystem" in m.reason, m.reason



def test_the_two_searches_meet_when_the_marked_state_is_ahead():
    m = marked_reachable([chain(16, "last")], (0,))
    assert m.reachable is True and m.direction == "meet"


def test_a_closed_forward_set_without_marking_decides():
    m = marked_reachable([chain(16, "first")], (15,))
    assert m.reachable is False and m.direction == "forward"


def test_a_closed_backward_set_without_the_state_decides():
    # marked 0 is reached by nothing: the backward set {0} is complete after one layer
    m = marked_reachable([chain(16, "first")], (1,))
    assert m.reachable is False and m.direction == "backward" and m.backward == 1


def test_too_many_marked_states_leave_the_forward_side_alone():
    m = marked_reachable([chain(16, "first")], (1,), max_states=1)
    assert m.reachable is None and "states" in m.reason


def test_the_state_bound_and_the_deadline_leave_it_undecided():
    line = [chain(40, "last")]
    # from 0 the two sides meet after 20 layers each, 40 states
    assert marked_reachable(line, (0,)).reachable is True
    m = marked_reachable(line, (0,), max_states=10)
    assert m.reachable is None and "more than 10 states" in m.reason
    m = marked_reachable(line, (0,), deadline=0.0)
    assert m.reachable is None and "time limit" in m.reason


def test_a_bad_state_is_refused():
    with pytest.raises(ValueError):
        marked_reachable([chain(4, "first")], (4,))
