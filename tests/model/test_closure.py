"""The layered forward closure that confirms big livelock claims (:func:`verifier.model.closure.reaches_marked`).

Against the naive reference (from a random state of a random product, reachable or not, a
marked state is reachable exactly when the reference's product started there has one) and the
plain depth-first search of :mod:`verifier.model.trace`; both key forms (a mixed-radix integer,
the row's bytes beyond 62 bits); slices smaller than a layer; the bounds give ``None`` or a
true answer, never a wrong one; the reference checker switches to it past its small search.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from verifier.model import closure
from verifier.model.automaton import Automaton, ComponentKind, Event
from verifier.model.closure import reaches_marked

import reference as ref
from small_models import chain
from strategies import models

SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _reference(components, state) -> bool:
    started = [ref.from_automaton(a.replace(initial=q)) for a, q in zip(components, state)]
    return bool(ref.sync_product(started)["marked"])


@settings(max_examples=120, **SETTINGS)
@given(models(), st.data(), st.sampled_from(["int", "bytes"]), st.sampled_from([1, 3, closure.SLICE]))
def test_equals_the_reference_from_any_state(model, data, keys, slice_rows):
    comps = model.components
    state = tuple(data.draw(st.integers(0, a.n_states - 1), label=a.name) for a in comps)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(closure, "KEY_BITS", 62 if keys == "int" else 0)  # 0: every product is "too large": row bytes
        mp.setattr(closure, "SLICE", slice_rows)
        got = reaches_marked(comps, state, 10**6)
    assert got is _reference(comps, state)


@settings(max_examples=60, **SETTINGS)
@given(models(), st.data(), st.integers(1, 40))
def test_a_bound_gives_none_or_the_truth(model, data, bound):
    comps = model.components
    state = tuple(data.draw(st.integers(0, a.n_states - 1), label=a.name) for a in comps)
    got = reaches_marked(comps, state, bound)
    assert got is None or got is _reference(comps, state)



def test_the_bounds():
    line = [chain(40, "last")]
    assert reaches_marked(line, (0,), 100) is True
    assert reaches_marked(line, (0,), 10) is None  # 40 states to the marked one
    assert reaches_marked(line, (0,), 100, deadline=0.0) is None
    assert reaches_marked([chain(40, "first")], (5,), 100) is False  # 35 states searched, none marked


def test_a_product_beyond_62_bits_is_keyed_by_rows():
    # 70 components of 2 states: 2^70 product states, a diagonal run of 2 reachable states
    go = Event("go")
    parts = [Automaton.from_transitions(f"C{i}", ComponentKind.PLANT, [go], ["0", "1"], "0", [("0", "go", "1")],
                                        marked=["1"] if i else ["0"]) for i in range(70)]
    assert closure.RowKeys([2] * 70).strides is None
    assert reaches_marked(parts, [0] * 70, 10) is False  # C0 leaves its only marked state


def test_the_reference_checker_searches_a_big_closure_by_layers(monkeypatch):
    """Past DFS_STATES the reference checker's answer comes from the layered closure."""
    from verifier.model import trace
    from verifier.result import Counterexample, Step, Trace

    calls = []
    real = closure.reaches_marked

    def spy(*args, **kwargs):
        calls.append(args[2])
        return real(*args, **kwargs)

    monkeypatch.setattr(closure, "reaches_marked", spy)
    monkeypatch.setattr(trace, "DFS_STATES", 5)
    line = chain(40, "first")
    t = Trace(("L",), ("0",), (Step("a", ("1",)),))
    conf = trace.check_counterexample(Counterexample("livelock", t), [line], max_states=1000)
    assert conf.ok and calls == [1000]
    good = chain(40, "last")
    conf = trace.check_counterexample(Counterexample("livelock", t), [good], max_states=1000)
    assert not conf.ok and not conf.undecided and "reachable" in conf.message

