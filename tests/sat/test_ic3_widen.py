"""IC3's group widening (verifier.sat.ic3.IC3.widen) on random automata, against the explicit engine.

Every component is made widenable (the joint system with a battery widens only its four extra components): the
verdicts equal the explicit engine's, every invariant (with negative atoms) is inductive and implies the property
in the whole state space (brute force), every counterexample replays, a widened invariant's certificate validates; with and without group dropping in
``mic``.
"""

from __future__ import annotations

import itertools
import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from strategies import models, predicates, render

from verifier.explicit.controllability import check_controllability
from verifier.explicit.invariant import check_invariant
from verifier.model.trace import check_counterexample
from verifier.result import Verdict
from verifier.sat.certificate import validate
from verifier.sat.encoding import atom_holds
from verifier.sat.engine import result_of
from verifier.sat.ic3 import IC3, check_ic3
from verifier.sat.problem import make_problem


def _inside(state, cubes) -> bool:
    return all(not all(atom_holds(state, a) for a in cb) for cb in cubes)


def _holds_everywhere(problem, cubes):
    enc = problem.encoding
    for state in itertools.product(*(range(n) for n in enc.sizes)):
        if not _inside(state, cubes):
            continue
        assert problem.is_good(state)
        for j in range(len(enc.events)):
            nxt = enc.successor(state, j)
            if nxt is not None:
                assert _inside(nxt, cubes)


@settings(max_examples=100, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(models(budget=400), st.data(), st.booleans())
def test_widened_ic3_agrees_with_the_explicit_engine(m, data, wide_mic):
    comps = m.components
    text = render(data.draw(predicates(comps)))
    for kind, pred, expected in (
        ("controllable", None, check_controllability(m.plants, m.specs).verdict),
        ("invariant", text, check_invariant(comps, text).verdict),
    ):
        pr = make_problem(kind, m.plants, m.specs, predicate=pred)
        pr.encoding.widen_components = frozenset(range(len(pr.encoding.sizes)))
        ic3 = IC3(pr, wide_mic=wide_mic)
        try:
            verdict, info = ic3.check()
            assert verdict is expected
            if verdict is Verdict.PASS:
                _holds_everywhere(pr, info)
                if any(q < 0 for cb in info for _c, q in cb):  # a widened invariant: its certificate validates
                    with tempfile.TemporaryDirectory() as tmp:
                        path = Path(tmp) / "c.json"
                        er = check_ic3(pr)
                        result_of(pr, er, certificate_path=path, predicate=pred)
                        assert validate(path).valid
            else:
                cex = pr.counterexample(pr.encoding.replay(info))
                assert check_counterexample(cex, comps, predicate=pr.predicate)
        finally:
            ic3.close()
