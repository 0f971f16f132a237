"""The explicit engine behind the common interface: ``check(problem, bounds) -> Result``.

Idea
----
Breadth-first enumeration of the reachable states of the synchronous product
(:mod:`verifier.explicit.explore`), then the check of each kind on the
explored graph.  Breadth-first order makes every counterexample a shortest
one; a PASS rests on the enumeration of every reachable state
(:data:`~verifier.result.ENUMERATED`).  A limit (states, time, memory) gives
UNKNOWN with the figures reached.

Limitations
-----------
Every reachable state is held in memory; see :mod:`verifier.explicit.nonblocking`
for the figures.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..problem import Bounds, Problem, ProblemKind
from ..resources import Progress
from ..result import ENUMERATED, Counterexample, Result, Verdict
from .explore import explore
from .nonblocking import check_nonblocking
from .product import SyncProduct

__all__ = ["check", "check_deadlock", "KINDS"]

KINDS = frozenset(ProblemKind)


def check_deadlock(components, *, limits=None, progress: Callable[[Progress], None] | None = None) -> Result:
    """Deadlock freedom: no reachable unmarked state without an enabled event (shortest witness)."""
    from ..resources import NO_LIMITS

    t0 = time.monotonic()
    sp = SyncProduct(tuple(components))
    space = explore(sp, record_edges="pairs", limits=limits or NO_LIMITS, progress=progress, phase="forward")
    if not space.complete:
        return Result(Verdict.UNKNOWN, space.n_states, space.n_transitions, time.monotonic() - t0,
                      reason=space.stop_reason, depth=space.depth)
    out = np.bincount(space.edges[0], minlength=space.n_states) if space.n_states else np.zeros(0, int)
    dead = (out == 0) & ~space.marked()
    if not dead.any():
        return Result(Verdict.PASS, space.n_states, space.n_transitions, time.monotonic() - t0,
                      depth=space.depth, proof=ENUMERATED)
    s = int(np.flatnonzero(dead)[0])
    trace = space.trace(s)
    cex = Counterexample("deadlock", trace,
                         message=f"deadlock after {len(trace)} events: no event is enabled and the state is not marked",
                         extra={"deadlock_states": int(dead.sum())})
    return Result(Verdict.FAIL, space.n_states, space.n_transitions, time.monotonic() - t0, cex, depth=space.depth)


def check(problem: Problem, bounds: Bounds = Bounds(), *, progress: Callable[[Progress], None] | None = None,
          **_ignored) -> Result:
    """Decide ``problem`` by enumeration within ``bounds``.

    Examples
    --------
    >>> from verifier.model.automaton import Automaton, ComponentKind, Event, EventKind
    >>> a = Event("a", EventKind.CONTROLLABLE)
    >>> g = Automaton.from_transitions("G", ComponentKind.PLANT, [a], ["0", "1"], "0", [("0", "a", "1")], marked=["0"])
    >>> check(Problem("nonblocking", [g])).verdict.value
    'fail'
    """
    limits = bounds.limits()
    k = problem.kind
    if k is ProblemKind.NONBLOCKING:
        return check_nonblocking(problem.components, stop_early=bounds.stop_early, limits=limits, progress=progress)
    if k is ProblemKind.CONTROLLABLE:
        from .controllability import check_controllability  # each kind's module when it runs (start-up)

        return check_controllability(problem.plants, problem.specs, stop_early=bounds.stop_early, limits=limits,
                                     progress=progress)
    if k is ProblemKind.INVARIANT:
        from .invariant import check_invariant

        return check_invariant(problem.components, problem.predicate, stop_early=bounds.stop_early, limits=limits,
                               progress=progress)
    if k is ProblemKind.DEADLOCK:
        return check_deadlock(problem.components, limits=limits, progress=progress)
    if k is ProblemKind.INCLUSION:
        from .language import check_inclusion

        return check_inclusion(problem.plants, problem.specs, limits=limits, progress=progress)
    if k is ProblemKind.REACHABLE:
        from .invariant import check_invariant

        r = check_invariant(problem.components, f"not ({problem.predicate})", stop_early=True, limits=limits,
                            progress=progress)
        if r.verdict is Verdict.FAIL:  # a state satisfying the target: its trace is the witness
            return Result(Verdict.PASS, r.states, r.transitions, r.seconds, r.counterexample,
                          reason="the target is reachable", depth=r.depth, counted=False)
        if r.verdict is Verdict.PASS:
            return Result(Verdict.FAIL, r.states, r.transitions, r.seconds, reason="the target is unreachable",
                          depth=r.depth, proof=ENUMERATED)
        return r
    raise ValueError(f"unknown problem kind {k!r}")
