"""The symbolic settlement of livelock claims (:func:`verifier.bdd.settle.marked_reachable`).

Against the naive reference: from a random state of a random product (reachable from the
initial state or not), a marked state is reachable exactly when the reference's product
started there has a marked state.  Also: each of the three ways to decide (the two sets
meet, the forward fixpoint completes, the backward one completes) and the bounds, which
give ``None`` (undecided), never an answer.
"""

from __future__ import annotations

import pytest

pytest.importorskip("dd.cudd", reason="the BDD engine needs the optional 'dd' package")

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from verifier.bdd.settle import marked_reachable
from verifier.problem import Bounds

import reference as ref
from small_models import chain
from strategies import models

SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _reference(components, state) -> bool:
    started = [ref.from_automaton(a.replace(initial=q)) for a, q in zip(components, state)]
    return bool(ref.sync_product(started)["marked"])


@settings(max_examples=50, **SETTINGS)
@given(models(), st.data())
def test_equals_the_reference_from_any_state(model, data):
    comps = model.components
    state = tuple(data.draw(st.integers(0, a.n_states - 1), label=a.name) for a in comps)
    s = marked_reachable(comps, state)
    assert s.reachable is _reference(comps, state), s.reason
    assert s.direction in ("meet", "forward", "backward")


@settings(max_examples=15, **SETTINGS)
@given(models())
def test_equals_the_reference_on_every_reachable_state(model):
    comps = model.components
    prod = ref.sync_product([ref.from_automaton(a) for a in comps])
    co = ref.coreachable(prod)
    for names in list(prod["states"])[:12]:
        state = tuple(a.states.index(q) for a, q in zip(comps, names))
        assert marked_reachable(comps, state).reachable is (names in co)



def test_the_two_sets_meet_when_the_marked_state_is_ahead():
    s = marked_reachable([chain(16, "last")], (0,))
    assert s.reachable is True and s.direction == "meet"


def test_a_closed_forward_set_without_marking_decides():
    # from 15 (the end of the line) nothing but the self-loop: the forward set is complete at once
    s = marked_reachable([chain(16, "first")], (15,))
    assert s.reachable is False and s.direction == "forward"


def test_a_closed_backward_set_without_the_state_decides():
    # marked 0 is reached by nothing: the backward set {0} is complete after one sweep, while
    # the forward set from 1 grows for 14 sweeps
    s = marked_reachable([chain(16, "first")], (1,))
    assert s.reachable is False and s.direction == "backward"


@pytest.mark.parametrize("bounds, max_nodes, why", [
    (Bounds(), 1, "node limit"),
    (Bounds(max_states=1), None, "state limit"),
])
def test_a_bound_leaves_it_undecided(bounds, max_nodes, why):
    s = marked_reachable([chain(16, "first")], (1,), bounds, max_nodes=max_nodes)
    assert s.reachable is None and why in s.reason


def test_the_deadline_leaves_it_undecided(monkeypatch):
    import verifier.bdd.engine as engine

    clock = iter(range(0, 10**6, 1000))  # every reading of the clock 1000 s later
    monkeypatch.setattr(engine.time, "monotonic", lambda: float(next(clock)))
    s = marked_reachable([chain(16, "first")], (1,), Bounds(timeout=10))
    assert s.reachable is None and "time limit" in s.reason


def test_a_bad_state_is_refused():
    with pytest.raises(ValueError):
        marked_reachable([chain(4, "first")], (4,))
