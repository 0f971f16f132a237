"""The confirmation of a counterexample (:func:`verifier.checks.runners.confirm`): replayed, refuted, or
too big to check -- and then no verdict.

A livelock claim ("no marked state is reachable from the end") needs a search from the end state.  The
reference checker's plain search has a budget; beyond it the claim is settled by the BDD fixpoints of
:mod:`verifier.bdd.settle`, then by the explicit meet-in-the-middle search of :mod:`verifier.model.meet`
(for every claimant: it shares no code with either engine), then by the explicit engine's search from that
state, never by the engine that made it (a bug there could make and confirm it): not the BDD fixpoints for a
BDD claim, not the explicit engine's search for an explicit one (the SAT engine's delegated livelocks included).  A claim either refutes is an
internal error; what nothing settles is ``unknown``, never ``fail``."""

from __future__ import annotations

from dataclasses import replace

import pytest

from verifier.checks import runners
from verifier.explicit.nonblocking import check_nonblocking
from verifier.formats.properties import CheckSpec
from verifier.model.automaton import Automaton, ComponentKind, Event, EventKind
from verifier.result import Counterexample, Result, Step, Trace, Verdict

try:
    import dd.cudd  # noqa: F401

    HAVE_DD = True
except ImportError:  # pragma: no cover - depends on the installation
    HAVE_DD = False
needs_dd = pytest.mark.skipif(not HAVE_DD, reason="the BDD settlement needs the optional 'dd' package")


def _livelocked():
    ev = [Event(n, EventKind.CONTROLLABLE) for n in "abc"]
    # 0 (marked) -a-> 1 -b-> 2 -c-> 1: from 1 on, events forever and no marking
    return [Automaton.from_transitions("A", ComponentKind.PLANT, ev, ["0", "1", "2"], "0",
                                       [("0", "a", "1"), ("1", "b", "2"), ("2", "c", "1")], marked=["0"])]


def _escapable():
    ev = [Event(n, EventKind.CONTROLLABLE) for n in "abcd"]
    # as above, but 2 -d-> 3 (marked): from 1 a marked state IS reachable
    return [Automaton.from_transitions("A", ComponentKind.PLANT, ev, ["0", "1", "2", "3"], "0",
                                       [("0", "a", "1"), ("1", "b", "2"), ("2", "c", "1"), ("2", "d", "3")],
                                       marked=["0", "3"])]


def _budgets(monkeypatch, replay_states=1, settle_states=None, settle_nodes=None, meet_states=None):
    monkeypatch.setattr(runners, "REPLAY_STATES", replay_states)
    if meet_states is not None:
        monkeypatch.setattr(runners, "MEET_STATES", meet_states)
    monkeypatch.setattr(runners, "REPLAY_STATES_OWN", replay_states)
    if settle_states is not None:
        monkeypatch.setattr(runners, "SETTLE_STATES", settle_states)
    if settle_nodes is not None:
        monkeypatch.setattr(runners, "SETTLE_NODES", settle_nodes)


def _outcome(engine, monkeypatch, delegated=None, **budgets):
    comps = _livelocked()
    r = check_nonblocking(comps)
    assert r.verdict is Verdict.FAIL and r.counterexample.kind == "livelock"
    _budgets(monkeypatch, **budgets)
    spec = CheckSpec("x", "nonblocking", "m.wmod")
    return runners.confirm(spec, replace(r, engine=engine, delegated=delegated), comps)


def _false_claim(engine, monkeypatch, **budgets):
    """A livelock claim after ``a`` on :func:`_escapable`, whose end state can reach a marked state."""
    comps = _escapable()
    trace = Trace(("A",), ("0",), (Step("a", ("1",)),))
    cex = Counterexample("livelock", trace, message="livelock after 1 events (a false claim)")
    r = Result(Verdict.FAIL, 4, 5, 0.0, cex, engine=engine)
    _budgets(monkeypatch, **budgets)
    return runners.confirm(CheckSpec("x", "nonblocking", "m.wmod"), r, comps)


def _no_bdd(monkeypatch):
    import verifier.bdd.settle as settle

    def refuse(*a, **k):  # pragma: no cover - reached only if the independence rule is broken
        raise AssertionError("a BDD claim was given to the BDD settlement")

    monkeypatch.setattr(settle, "marked_reachable", refuse)


def test_within_the_reference_budget_a_livelock_is_replayed(monkeypatch):
    out = _outcome("compositional", monkeypatch, replay_states=100)
    assert out.replayed and out.verdict == "fail" and out.replay_message == "confirmed"


@needs_dd
def test_beyond_it_another_engines_true_livelock_is_settled_by_the_bdd_search(monkeypatch):
    out = _outcome("compositional", monkeypatch, settle_states=1)  # the explicit search could not settle it
    assert out.replayed and out.verdict == "fail"
    assert "BDD search" in out.replay_message and "no marked state is reachable" in out.replay_message
    cex = out.to_json()["counterexample"]  # the JSON says how it was confirmed
    assert cex["replayed"] and "BDD search" in cex["replay_message"]


@needs_dd
@pytest.mark.parametrize("engine", ["compositional", "sat"])
def test_a_false_livelock_claim_is_refuted_by_the_bdd_search(engine, monkeypatch):
    out = _false_claim(engine, monkeypatch, settle_states=1)
    assert out.error and "refuted" in out.error and "BDD search" in out.error
    assert not out.replayed


@needs_dd
def test_when_the_bdd_search_stops_the_explicit_search_settles(monkeypatch):
    out = _outcome("compositional", monkeypatch, settle_nodes=1, meet_states=1)
    assert out.replayed and out.verdict == "fail"
    assert "explicit search" in out.replay_message and "2 states reachable" in out.replay_message


@needs_dd
def test_when_the_bdd_search_stops_the_meet_in_the_middle_search_settles(monkeypatch):
    out = _outcome("compositional", monkeypatch, settle_nodes=1)
    assert out.replayed and out.verdict == "fail" and "meet-in-the-middle" in out.replay_message


@needs_dd
@pytest.mark.parametrize("engine, delegated", [("explicit", None), (None, None), ("partitioned", None),
                                                ("sat", "livelock: explicit engine")])
def test_an_explicit_claim_is_settled_by_the_bdd_search_never_by_the_explicit_one(engine, delegated, monkeypatch):
    out = _outcome(engine, monkeypatch, delegated=delegated)
    assert out.replayed and out.verdict == "fail" and "BDD search" in out.replay_message
    # the BDD search stopped: the meet-in-the-middle search (not the explicit engine's code) settles it
    out = _outcome(engine, monkeypatch, delegated=delegated, settle_nodes=1)
    assert out.replayed and out.verdict == "fail" and "meet-in-the-middle" in out.replay_message
    # both stopped: the explicit engine's search, which could settle it, is not asked
    out = _outcome(engine, monkeypatch, delegated=delegated, settle_nodes=1, meet_states=1)
    assert out.verdict == "unknown" and not out.replayed and out.result.counterexample is None
    assert "could not be confirmed" in out.result.reason and "explicit search from it" not in out.result.reason
    assert "BDD node limit" in out.result.reason and "explicit search stopped" in out.result.reason


def test_a_bdd_claim_is_never_given_to_the_bdd_search(monkeypatch):
    _no_bdd(monkeypatch)
    out = _outcome("bdd", monkeypatch)
    assert out.replayed and out.verdict == "fail" and "meet-in-the-middle" in out.replay_message
    out = _false_claim("bdd", monkeypatch)
    assert out.error and "refuted" in out.error and "meet-in-the-middle" in out.error
    # without the meet-in-the-middle search, the explicit engine's search settles it
    out = _outcome("bdd", monkeypatch, meet_states=1)
    assert out.replayed and out.verdict == "fail" and "2 states reachable" in out.replay_message
    out = _false_claim("bdd", monkeypatch, meet_states=1)
    assert out.error and "refuted" in out.error and "explicit search" in out.error


def test_a_bdd_claim_the_explicit_search_cannot_settle_is_unknown(monkeypatch):
    _no_bdd(monkeypatch)
    out = _outcome("bdd", monkeypatch, settle_states=1, meet_states=1)
    assert out.verdict == "unknown" and "explicit search from it stopped" in out.result.reason


@needs_dd
def test_what_neither_search_settles_is_unknown(monkeypatch):
    out = _outcome("compositional", monkeypatch, settle_states=1, settle_nodes=1, meet_states=1)
    assert out.verdict == "unknown" and out.result.counterexample is None
    assert "BDD node limit" in out.result.reason and "explicit search from it stopped" in out.result.reason


@needs_dd
def test_the_checks_deadline_bounds_the_bdd_search(monkeypatch):
    import time

    from verifier.resources import Limits

    comps = _livelocked()
    r = replace(check_nonblocking(comps), engine="explicit")
    _budgets(monkeypatch)
    out = runners.confirm(CheckSpec("x", "nonblocking", "m.wmod"), r, comps,
                          limits=Limits(deadline=time.monotonic() - 1))
    assert out.verdict == "unknown" and "time limit" in out.result.reason


def test_the_claimant():
    r = Result(Verdict.FAIL, engine="sat")
    assert runners.claimant(r) == "sat"
    assert runners.claimant(replace(r, delegated="livelock: explicit engine")) == "explicit"
    assert runners.claimant(replace(r, engine=None)) == "explicit"
    assert runners.claimant(replace(r, engine="bdd")) == "bdd"
    assert runners.claimant_of("sat", "livelock: explicit engine") == "explicit" and runners.claimant_of(None) == "explicit"


@pytest.mark.slow
def test_a_bdd_livelock_on_tline_1_block_grown_to_20_is_confirmed():
    """The BDD engine's own claim at 10^20 states: no BDD settlement, the explicit engine's search
    cannot end, the meet-in-the-middle search on a subsystem around the unmarked components decides."""
    pytest.importorskip("dd.cudd")
    from pathlib import Path

    from verifier.checks.outcome import Context
    from verifier.formats.io import load_model

    path = Path(__file__).resolve().parents[2] / "models/waters/transfer_line/tline_1_block.wmod"
    model = load_model(path, params={"N": 20})
    spec = CheckSpec("x", "nonblocking", str(path), options={"engine": "bdd", "params": {"N": "20"}})
    out = runners.RUNNERS["nonblocking"](spec, model, Context())
    assert out.verdict == "fail" and out.replayed, out.result.reason
    assert "meet-in-the-middle" in out.replay_message and "subsystem" in out.replay_message


@needs_dd
@pytest.mark.slow
def test_tline_2_block_grown_to_20_is_confirmed_by_the_bdd_search():
    """The case this settlement is for: 10^20 states, a livelock after one event (compositional)."""
    from pathlib import Path

    from verifier.checks.outcome import Context
    from verifier.formats.io import load_model

    path = Path(__file__).resolve().parents[2] / "models/waters/transfer_line/tline_2_block.wmod"
    model = load_model(path, params={"N": 20})
    spec = CheckSpec("x", "nonblocking", str(path), options={"engine": "compositional", "params": {"N": "20"}})
    out = runners.RUNNERS["nonblocking"](spec, model, Context())
    assert out.verdict == "fail" and out.replayed, out.result.reason
    assert "BDD search" in out.replay_message


def test_the_reference_budget_shrinks_with_the_number_of_components():
    assert runners.replay_budget(200_000, 1) == runners.replay_budget(200_000, runners.REPLAY_WIDTH) == 200_000
    assert runners.replay_budget(200_000, 100) == 200_000 * runners.REPLAY_WIDTH // 100
    assert runners.replay_budget(200_000, 10**9) == runners.REPLAY_STATES_MIN
    assert runners.replay_budget(10, 10**9) == 10  # a budget forced small stays small
