"""Explicit backward search from the marked states: can one given product state reach a marked one?

Idea
----
A livelock claim says that from the end state ``s`` of its trace no marked
state of the synchronous product is reachable.  The replay of
:mod:`verifier.model.trace` searches *forward* from ``s``, which cannot end
when everything reachable from ``s`` is huge (the blocking transfer lines
grown to ``N = 20``: about 10^20 states).  This module searches *backward*:
the states that reach a marked state (the coreachable set) are grown by
breadth-first search from the marked product states over the inverse
transitions, and ``s`` reaches a marked state exactly when it is among them.
When the coreachable set is small (the blocking transfer lines: two states)
the search ends at once, whatever the size of the forward closure.

The search is confined to ``Omega``, the product over the components of
the local states each reaches from its own state in ``s`` alone (ignoring
synchronisation): every state on a path from ``s`` lies in ``Omega``, so
``s`` reaches a marked state iff it lies in the backward closure, inside
``Omega``, of the marked states of ``Omega`` -- and that closure can be far
smaller than the whole coreachable set (``tline_1_block`` at ``N = 20``:
2,097,152 states reach a marked one, most of them unreachable from ``s``).

The predecessors of a product state ``t`` by an event ``e`` are the states
that agree with ``t`` outside the participants of ``e`` and, on every
participant ``c``, are in a local state ``q`` with ``delta_c(q, e) = t_c``
(the cartesian product over the participants of their local predecessor
lists); a participant without a local predecessor means no predecessor.  The
marked product states are the cartesian product of the components' marked
states.  Nothing here uses an engine: it reads the automata's transition
tables only, so it can settle a claim of any engine, the BDD engine's
included (:func:`verifier.checks.runners.confirm`).

Bounds
------
``max_states`` on the marked states and the coreachable states found, and a
``deadline`` (``time.monotonic()``), checked every 256 states: either stops
the search with ``None`` (undecided), never a guess.

Limitations
-----------
Where many states reach a marked one (most nonblocking models) the search is
as big as the coreachable set and stops at its bound; the forward search of
the replay and the BDD settlement cover those.
"""

from __future__ import annotations

import itertools
import math
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .automaton import Automaton

__all__ = ["Coreach", "reaches_marked"]


@dataclass(frozen=True)
class Coreach:
    """The answer of :func:`reaches_marked`.

    Attributes
    ----------
    reachable : bool or None
        A marked state is reachable from the state; ``None`` when a bound stopped the search.
    states : int
        Coreachable states found.
    reason : str
    """

    reachable: bool | None
    states: int
    reason: str


def _local_reach(a: Automaton, q0: int) -> set[int]:
    """The states of ``a`` alone reachable from ``q0`` (every event allowed)."""
    seen = {q0}
    stack = [q0]
    while stack:
        q = stack.pop()
        for t in a.delta[q].tolist():
            if t >= 0 and t not in seen:
                seen.add(t)
                stack.append(t)
    return seen


def _inverse(a: Automaton, keep: set[int]) -> list[dict[int, tuple[int, ...]]]:
    """Per event column of ``a``: target -> the sources in ``keep`` that reach it by that event."""
    out = []
    for j in range(a.n_events):
        col = a.delta[:, j]
        src = np.flatnonzero(col >= 0)
        inv: dict[int, list[int]] = {}
        for q, t in zip(src.tolist(), col[src].tolist()):
            if q in keep and t in keep:
                inv.setdefault(t, []).append(q)
        out.append({t: tuple(qs) for t, qs in inv.items()})
    return out


def reaches_marked(components: Sequence[Automaton], state: Sequence[int], *, max_states: int = 1_000_000,
                   deadline: float | None = None) -> Coreach:
    """Whether the product state ``state`` (local state indices) reaches a marked state, by backward search.

    Parameters
    ----------
    components : sequence of Automaton
        The synchronous product's components.
    state : sequence of int
        One local state index per component.
    max_states : int
        Bound on the marked and coreachable states held.
    deadline : float, optional
        ``time.monotonic()`` value at which the search stops (undecided).

    Examples
    --------
    >>> from verifier.model.automaton import Automaton, ComponentKind, Event
    >>> g = Automaton.from_transitions("G", ComponentKind.PLANT, [Event("a"), Event("b")], ["0", "1", "2"], "0",
    ...                                [("0", "a", "1"), ("1", "b", "1"), ("0", "b", "2")], marked=["2"])
    >>> reaches_marked([g], [0]).reachable, reaches_marked([g], [1]).reachable
    (True, False)
    """
    comps = list(components)
    target = tuple(int(q) for q in state)
    local = [_local_reach(a, q) for a, q in zip(comps, target)]
    marked_local = [[q for q in np.flatnonzero(a.marked).tolist() if q in ok] for a, ok in zip(comps, local)]
    n_marked = math.prod(len(m) for m in marked_local)
    if n_marked > max_states:
        return Coreach(None, 0, f"more than {max_states:,} marked states to start the backward search from")
    events: dict[str, list[tuple[int, dict]]] = {}
    for c, a in enumerate(comps):
        inv = _inverse(a, local[c])
        for j, name in enumerate(a.event_names):
            events.setdefault(name, []).append((c, inv[j]))
    moves = list(events.values())
    seen = set(itertools.product(*marked_local))
    if target in seen:
        return Coreach(True, len(seen), "the state is marked")
    queue = deque(seen)
    n = 0
    while queue:
        t = queue.popleft()
        n += 1
        if n % 256 == 0 and deadline is not None and time.monotonic() > deadline:
            return Coreach(None, len(seen), "the backward search stopped: time limit reached")
        for parts in moves:
            choices = []
            for c, inv in parts:
                qs = inv.get(t[c])
                if not qs:
                    break
                choices.append(qs)
            else:
                cs = [c for c, _ in parts]
                for pick in itertools.product(*choices):
                    s = list(t)
                    for c, q in zip(cs, pick):
                        s[c] = q
                    s = tuple(s)
                    if s in seen:
                        continue
                    if s == target:
                        return Coreach(True, len(seen) + 1, "a marked state is reachable (backward search)")
                    seen.add(s)
                    if len(seen) > max_states:
                        return Coreach(None, len(seen), f"the backward search stopped: more than {max_states:,} "
                                                        "states reach a marked state")
                    queue.append(s)
    return Coreach(False, len(seen), f"no marked state is reachable: the {len(seen):,} states that reach one "
                                     "(backward search from the marked states, complete) do not include it")
