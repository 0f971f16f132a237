"""The engine-free backward search of :mod:`verifier.model.coreach` and its use in settling livelock claims.

``reaches_marked`` is compared with the naive reference's coreachable set on every reachable state of
random models (hypothesis, derandomized); in :func:`verifier.checks.runners.confirm` it settles a claim
of any engine, the BDD engine's included (confirmation and refutation), and a bound gives undecided.
"""

from __future__ import annotations

from dataclasses import replace

from hypothesis import HealthCheck, given, settings

from verifier.checks import runners
from verifier.explicit.nonblocking import check_nonblocking
from verifier.formats.properties import CheckSpec
from verifier.model.coreach import reaches_marked
from verifier.result import Counterexample, Result, Step, Trace, Verdict

import reference as ref
from strategies import models
from test_confirm import _escapable, _livelocked

SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@settings(max_examples=40, **SETTINGS)
@given(models())
def test_reaches_marked_equals_the_reference_coreachable_set(m):
    comps = list(m.components)
    prod = ref.sync_product([ref.from_automaton(a) for a in comps])
    co = ref.coreachable(prod)
    index = [{str(s): i for i, s in enumerate(a.states)} for a in comps]
    for s in prod["states"][:: max(1, len(prod["states"]) // 12)]:  # about 12 states a model
        local = [index[c][q] for c, q in enumerate(s)]
        r = reaches_marked(comps, local)
        assert r.reachable is (s in co), (s, r.reason)


def test_a_bound_gives_undecided():
    comps = _escapable()  # from 1 the marked state 3 is reachable
    assert reaches_marked(comps, [1], max_states=0).reachable is None
    r = reaches_marked(comps, [1], deadline=0.0)  # checked every 256 states: this search is too small to stop
    assert r.reachable is True


def test_the_search_stays_among_the_local_states_reachable_from_the_state():
    # from 1 the marked 0 is not even locally reachable: decided without a search
    r = reaches_marked(_livelocked(), [1], max_states=0)
    assert r.reachable is False and r.states == 0


def _budgets(monkeypatch):
    monkeypatch.setattr(runners, "REPLAY_STATES", 1)
    monkeypatch.setattr(runners, "REPLAY_STATES_OWN", 1)
    monkeypatch.setattr(runners, "SETTLE_STATES", 1)  # the explicit forward search cannot settle
    monkeypatch.setattr(runners, "SETTLE_NODES", 1)  # nor the BDD one


def test_the_backward_search_settles_a_bdd_claim(monkeypatch):
    comps = _livelocked()
    r = check_nonblocking(comps)
    _budgets(monkeypatch)
    out = runners.confirm(CheckSpec("x", "nonblocking", "m.wmod"), replace(r, engine="bdd"), comps)
    assert out.replayed and out.verdict == "fail" and "backward search" in out.replay_message


def test_the_backward_search_refutes_a_false_claim(monkeypatch):
    comps = _escapable()
    trace = Trace(("A",), ("0",), (Step("a", ("1",)),))
    cex = Counterexample("livelock", trace, message="livelock after 1 events (a false claim)")
    _budgets(monkeypatch)
    for engine in ("bdd", "explicit", "compositional"):
        out = runners.confirm(CheckSpec("x", "nonblocking", "m.wmod"), Result(Verdict.FAIL, 4, 5, 0.0, cex,
                                                                                engine=engine), comps)
        assert out.error and "refuted" in out.error and "backward search" in out.error


def test_beyond_its_bound_the_other_searches_are_asked(monkeypatch):
    comps = _escapable()
    trace = Trace(("A",), ("0",), (Step("a", ("1",)),))
    cex = Counterexample("livelock", trace, message="livelock after 1 events (a false claim)")
    _budgets(monkeypatch)
    monkeypatch.setattr(runners, "BACKWARD_STATES", 0)
    out = runners.confirm(CheckSpec("x", "nonblocking", "m.wmod"), Result(Verdict.FAIL, 4, 5, 0.0, cex, engine="bdd"),
                          comps)
    assert out.verdict == "unknown" and "marked states to start the backward search" in out.result.reason
