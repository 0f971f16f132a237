"""IC3: proofs with inductive invariants, counterexamples, lifting, shrinking, limits."""

from __future__ import annotations

import itertools
import time

from conftest import AUV, SHARED
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from strategies import models, predicates, render

from verifier.automaton import Automaton, ComponentKind, Event, EventKind
from verifier.certificate import validate
from verifier.controllability import check_controllability
from verifier.encoding import NO_LEMMAS, make_problem, subproduct_lemmas
from verifier.ic3 import IC3, check_ic3, shrink_invariant
from verifier.invariant import check_invariant
from verifier.result import Verdict
from verifier.sat_engine import SatOptions, check_sat
from verifier.trace import check_counterexample
from verifier.wmod import read_wmod

C, U = EventKind.CONTROLLABLE, EventKind.UNCONTROLLABLE
AUV_INVARIANT = "not (G_md == R and G_m == R)"


def _holds_everywhere(problem, cubes):
    """Brute force: the clauses are inductive and imply the property (small models only)."""
    enc = problem.encoding
    for state in itertools.product(*(range(n) for n in enc.sizes)):
        inside = all(any(state[c] != q for c, q in cb) for cb in cubes)
        if not inside:
            continue
        assert problem.is_good(state)
        for j in range(len(enc.events)):
            nxt = enc.successor(state, j)
            if nxt is not None:
                assert all(any(nxt[c] != q for c, q in cb) for cb in cubes)


def test_auv_proofs_without_lemmas(auv):
    for kind, pred in (("controllable", None), ("invariant", AUV_INVARIANT)):
        pr = make_problem(kind, auv.plants, auv.specifications, predicate=pred)
        r = check_ic3(pr, lemmas=NO_LEMMAS, deadline=time.monotonic() + 60)
        assert r.verdict is Verdict.PASS, r.reason
        assert r.proof.kind == "invariant" and r.proof.cubes and r.proof.lemmas == 0
        assert r.stats["learnt"] > 0 and r.depth >= 2


def test_auv_proof_with_lemmas_converges_at_once(auv):
    pr = make_problem("invariant", auv.plants, auv.specifications, predicate=AUV_INVARIANT)
    r = check_ic3(pr, lemmas=subproduct_lemmas(pr.encoding))
    assert r.verdict is Verdict.PASS and r.depth == 2 and r.stats["learnt"] == 0


def test_deadlock_without_successors_is_found():
    # regression: with an unguarded T in the frame solvers a state with no successor is invisible
    a = Event("a", C)
    g = Automaton.from_transitions("G", ComponentKind.PLANT, [a], ["0", "1", "2"], "0", [("0", "a", "1"), ("1", "a", "2")], marked=["0"])
    pr = make_problem("deadlock", [g])
    r = check_ic3(pr)
    assert r.verdict is Verdict.FAIL and len(r.run) == 2
    assert check_counterexample(pr.counterexample(r.run), [g])


def test_counterexamples_replay(auv):
    m = read_wmod(SHARED / "benchmarks" / "waters" / "simple" / "ipc.wmod")
    for kind in ("controllable", "deadlock"):
        pr = make_problem(kind, m.plants, m.specifications)
        r = check_ic3(pr, lemmas=subproduct_lemmas(pr.encoding), deadline=time.monotonic() + 60)
        assert r.verdict is Verdict.FAIL and r.stats["shortest"] is False
        assert check_counterexample(pr.counterexample(r.run), m.plants + m.specifications)


def test_shrunk_invariant_is_smaller_and_still_validates(auv, tmp_path):
    pr = make_problem("controllable", auv.plants, auv.specifications)
    r = check_ic3(pr, lemmas=subproduct_lemmas(pr.encoding))
    small = shrink_invariant(pr, r.proof.cubes)
    assert 0 < len(small) < len(r.proof.cubes)
    res = check_sat(
        "controllable", auv.plants, auv.specifications, method="ic3", certificate_path=tmp_path / "c.json", model_file=AUV
    )
    assert res.details["invariant_clauses"] < res.details["invariant_clauses_raw"]
    assert validate(tmp_path / "c.json").valid


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(models(budget=300))
def test_lifted_predecessors_reach_the_successor_cube(m):
    pr = make_problem("deadlock", m.plants, m.specs)
    enc = pr.encoding
    ic3 = IC3(pr)
    try:
        states = list(itertools.product(*(range(n) for n in enc.sizes)))
        for state, j in itertools.islice(itertools.product(states, range(len(enc.events))), 200):
            nxt = enc.successor(state, j)
            if nxt is None:
                continue
            succ = frozenset((c, q) for c, q in enumerate(nxt) if c % 2 == 0)  # some partial cube
            lifted = ic3.lift_predecessor(frozenset(enumerate(state)), j, succ)
            fixed = dict(lifted)
            for other in states:
                if all(other[c] == q for c, q in fixed.items()):
                    n2 = enc.successor(other, j)
                    assert n2 is not None and all(n2[c] == q for c, q in succ)
    finally:
        ic3.close()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(models(budget=400), st.data())
def test_ic3_agrees_with_the_explicit_engine(m, data):
    comps = m.components
    ex = check_controllability(m.plants, m.specs)
    pr = make_problem("controllable", m.plants, m.specs)
    r = check_ic3(pr, lemmas=NO_LEMMAS)
    assert r.verdict is ex.verdict
    if r.verdict is Verdict.PASS:
        _holds_everywhere(pr, r.proof.cubes)
    else:
        assert check_counterexample(pr.counterexample(r.run), comps)
    text = render(data.draw(predicates(comps)))
    ex = check_invariant(comps, text)
    pr = make_problem("invariant", m.plants, m.specs, predicate=text)
    r = check_ic3(pr, lemmas=subproduct_lemmas(pr.encoding))
    assert r.verdict is ex.verdict
    if r.verdict is Verdict.PASS:
        _holds_everywhere(pr, r.proof.cubes)
    else:
        assert check_counterexample(pr.counterexample(r.run), comps, predicate=pr.predicate)


def test_limits_give_unknown(auv):
    pr = make_problem("invariant", auv.plants, auv.specifications, predicate=AUV_INVARIANT)
    r = check_ic3(pr, max_frames=2)
    assert r.verdict is Verdict.UNKNOWN and "frame limit" in r.reason
    m = read_wmod(SHARED / "benchmarks" / "waters" / "simple" / "ipc_lswitch_sup.wmod")
    pr = make_problem("deadlock", m.plants, m.specifications)
    t0 = time.monotonic()
    r = check_ic3(pr, deadline=time.monotonic() + 1.0)
    assert r.verdict is Verdict.UNKNOWN and "timeout" in r.reason and time.monotonic() - t0 < 5


def test_auto_shortens_ic3_counterexamples():
    m = read_wmod(SHARED / "benchmarks" / "waters" / "simple" / "ipc.wmod")
    r = check_sat("deadlock", m.plants, m.specifications, options=SatOptions(auto_bmc_depth=3))
    assert r.verdict is Verdict.FAIL and r.details["shortest"]
    from verifier.nonblocking import check_nonblocking

    ex = check_nonblocking(m.system)
    assert ex.counterexample.kind in ("deadlock", "livelock")
    assert check_counterexample(r.counterexample, m.system)
    assert r.details["method"] in ("auto:ic3+bmc", "auto:ic3")
    # nothing shorter exists: BMC at every smaller depth finds nothing
    b = check_sat("deadlock", m.plants, m.specifications, method="bmc", depth=len(r.counterexample.trace) - 1)
    assert b.verdict is Verdict.UNKNOWN
