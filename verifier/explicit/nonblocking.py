"""Nonblocking (conflict) check of a synchronous product.

Definition
----------
A product is *nonblocking* iff from every reachable state some marked state
is reachable (``pre(Lm) = L``).  A reachable state from which no marked state
is reachable is *blocking*: a *deadlock* if no event is enabled there, a
*livelock* otherwise (the system can move forever without ever completing a
task).  A set of automata is *nonconflicting* iff their product is
nonblocking; this is the same check.

Algorithm
---------
Forward BFS recording edges (:func:`verifier.explicit.explore.explore`), then a
backward BFS from the marked states over the predecessor lists
(:func:`verifier.explicit.explore.backward`).  The blocking state with the smallest id
is one of minimal depth, so its BFS path is a shortest counterexample.  This
is the monolithic algorithm of the Waters conflict checker; compositional
abstraction is not used.

With ``stop_early`` the forward search also looks for *deadlocks* (unmarked
states where no event is enabled: a property of the state's local rows,
evaluated on every new state) and stops at the first BFS layer that holds
one, as the Waters conflict checker does: the answer is ``FAIL`` with a
shortest *deadlock* (a livelock nearer to the initial state may exist: only
the full search's backward pass can tell) and partial state counts
(``counted`` False).  A product without a deadlock is searched to the end and
decided as without ``stop_early``.

Limitations: the whole reachable state space and its edges are held in
memory (about 20 bytes a state plus 10 bytes a transition for the AUV models).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from ..errors import LimitReached
from ..model.automaton import Automaton
from .explore import ReverseGraph, backward, explore
from .grouping import dense_fits, grouped_product
from .product import SyncProduct
from ..resources import NO_LIMITS, Limits, Progress
from ..result import ENUMERATED, Counterexample, Result, Verdict

__all__ = ["check_nonblocking", "blocking_counterexample", "deadlocks"]


def blocking_counterexample(space, s: int, n_block: int | None) -> Counterexample:
    """The trace to blocking state ``s`` (the least blocking id: a shortest trace), classified as deadlock
    or livelock; ``n_block`` is the number of blocking states, None where not all are known (a search
    stopped early), and then ``extra["blocking_states"]`` is left out."""
    sp = space.product
    row = space.local[s]
    enabled = sp.enabled_events(row)
    trace = space.trace(s)
    if not enabled:
        kind = "deadlock"
        msg = f"deadlock after {len(trace)} events: no event is enabled and the state is not marked"
    else:
        kind = "livelock"
        names = ", ".join(sp.events[j].name for j in enabled[:8]) + (", ..." if len(enabled) > 8 else "")
        msg = (
            f"livelock after {len(trace)} events: events remain possible ({names}) "
            "but no marked state can be reached any more"
        )
    urow = sp.user_rows(row[None, :])[0]
    unmarked = [a.name for c, a in enumerate(sp.user_components) if not a.marked[int(urow[c])]]
    return Counterexample(
        kind,
        trace,
        message=msg,
        extra={
            **({} if n_block is None else {"blocking_states": n_block}),
            "enabled": [sp.events[j].name for j in enabled],
            "unmarked_components": unmarked,
        },
    )


def deadlocks(sp: SyncProduct) -> Callable[[np.ndarray], np.ndarray]:
    """``rows -> mask``: which product states (local rows of ``sp``) are unmarked with no event enabled."""
    enabled = [[col >= 0 for col in sp.columns[j]] for j in range(len(sp.events))]
    participants = sp.participants

    def dead(rows: np.ndarray) -> np.ndarray:
        out = ~sp.marked(rows)
        for j, ens in enumerate(enabled):
            idx = np.flatnonzero(out)
            if idx.size == 0:
                break
            ok = np.ones(idx.size, dtype=bool)
            for p, en in zip(participants[j], ens):
                ok &= en[rows[idx, p]]
            out[idx[ok]] = False
        return out

    return dead


def check_nonblocking(
    components: Sequence[Automaton],
    *,
    stop_early: bool = False,
    grouping: bool | None = None,
    limits: Limits = NO_LIMITS,
    progress: Callable[[Progress], None] | None = None,
) -> Result:
    """Decide whether the synchronous product of ``components`` is nonblocking.

    Parameters
    ----------
    components : sequence of Automaton
    grouping : bool or None
        Pre-compose coupled components to shrink the state encoding
        (:mod:`verifier.explicit.grouping`; exact).  ``None`` (default): only when the
        plain encoding would need the hash index.
    limits : Limits
        State, memory and time limits; reaching one gives ``UNKNOWN``.
    progress : callable, optional

    Returns
    -------
    Result
        ``PASS``; or ``FAIL`` with a deadlock / livelock counterexample (the
        shortest trace to a blocking state) and ``details["blocking_states"]``;
        or ``UNKNOWN`` with the limit in ``reason``.  ``stop_early``: a ``FAIL``
        found by the deadlock search carries a shortest deadlock and partial counts
        (module note).

    Examples
    --------
    >>> from verifier.model.automaton import Automaton, ComponentKind, Event
    >>> a = Automaton.from_transitions("A", ComponentKind.PLANT, [Event("x")], ["0", "1"], "0",
    ...                                [("0", "x", "1")], marked=["0"])
    >>> check_nonblocking([a]).verdict.value
    'fail'
    """
    t0 = time.monotonic()
    if grouping is None:
        grouping = not dense_fits(components) and len(components) > 1
    sp = grouped_product(components) if grouping else SyncProduct(components)
    space = explore(sp, record_edges="reverse", limits=limits, progress=progress, phase="forward",
                    predicate=deadlocks(sp) if stop_early else None, stop_at_violation=stop_early)
    if stop_early and space.bad.size:
        cex = blocking_counterexample(space, int(space.bad.min()), None)  # (the least id: of the least depth)
        return Result(Verdict.FAIL, space.n_states, space.n_transitions, time.monotonic() - t0, cex,
                      details={"stopped_early": "at the first BFS layer with a deadlock"}, depth=space.depth,
                      counted=False)
    if not space.complete:
        return Result(Verdict.UNKNOWN, space.n_states, space.n_transitions, time.monotonic() - t0, reason=space.stop_reason)
    t1 = time.monotonic()
    marked = space.marked()
    graph = ReverseGraph(space, consume=True)  # (the edges are not needed afterwards: their memory goes)
    t2 = time.monotonic()
    try:
        co = backward(graph, marked, progress=progress, phase="coreachability", limits=limits)
    except LimitReached as exc:
        return Result(Verdict.UNKNOWN, space.n_states, space.n_transitions, time.monotonic() - t0, reason=exc.reason)
    t3 = time.monotonic()
    blocking = ~co
    details = {
        "marked_states": int(np.count_nonzero(marked)),
        "phases": {"forward": round(t1 - t0, 3), "predecessors": round(t2 - t1, 3), "backward": round(t3 - t2, 3)},
    }
    if not blocking.any():
        return Result(Verdict.PASS, space.n_states, space.n_transitions, time.monotonic() - t0, details=details,
                      depth=space.depth, proof=ENUMERATED)
    cex = blocking_counterexample(space, int(np.flatnonzero(blocking)[0]), int(np.count_nonzero(blocking)))
    details["blocking_states"] = cex.extra["blocking_states"]
    return Result(Verdict.FAIL, space.n_states, space.n_transitions, time.monotonic() - t0, cex, details=details,
                  depth=space.depth)
