"""Layered forward closure: is a marked state reachable from one given state?

Idea
----
The reference checker (:mod:`verifier.model.trace`) confirms a livelock claim
by searching everything reachable from the trace's end state ``s`` for a
marked state.  Its plain depth-first search over tuples, one
:meth:`~verifier.model.automaton.Automaton.step` per component and event,
runs at about 20,000 states a second on a model of 70 events: the 169,000
states behind the livelock of ``koordwsp_block`` took 10 s, five times the
check that found it.  This module answers the same question breadth-first
on whole layers, with numpy:

* a layer is an array of rows of local state indices, one column per
  component;
* the successors by an event are the rows where every component having the
  event defines it (``delta[row[i], column]`` not -1), with those columns
  replaced by their targets; the other columns stay;
* the rows are made keys, either one integer (the mixed-radix number of the
  row, when the product of the component sizes is below 2^62) or the row's
  bytes (a numpy ``void`` scalar); a layer's new keys are those not among the
  keys seen so far, which stay in one sorted array (``np.unique``,
  ``np.searchsorted`` and a merge by a stable sort).

The answer is True as soon as a row of a layer is marked in every component,
False when a layer brings nothing new, None when ``max_states`` keys are
seen or the deadline passes.

Independence
------------
It is written on :class:`~verifier.model.automaton.Automaton` alone (its
``delta`` table and ``marked`` vector) and numpy's sorting: no product
encoding, state index, hash table or compiled kernel of the explicit engine
(:mod:`verifier.explicit`), so a claim of that engine is still checked by
code it does not share.  ``tests/model/test_closure.py`` holds it equal to
the plain depth-first search on random automata.

Limitations
-----------
Memory is that of the seen keys (8 bytes a state, or 4 bytes per component
beyond 62 bits) and of one layer's successor rows (4 bytes per component and
row, events times the layer); ``max_states`` bounds the first, and a layer is
expanded in slices of :data:`SLICE` rows to bound the second.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from .automaton import Automaton

__all__ = ["reaches_marked", "RowKeys", "KEY_BITS", "SLICE"]

#: rows of a layer expanded at once (bounds the successor rows held: events x SLICE)
SLICE = 1 << 16

#: a product of fewer than 2^KEY_BITS states is keyed by one int64 per state, a larger one by the rows' bytes
KEY_BITS = 62


def _moves(comps: Sequence[Automaton]) -> list[list[tuple[int, int]]]:
    """For each event of the union alphabet: the (component, column) pairs of the components having it."""
    moves: dict[str, list[tuple[int, int]]] = {}
    for i, a in enumerate(comps):
        for j, e in enumerate(a.events):
            moves.setdefault(e.name, []).append((i, j))
    return list(moves.values())


class RowKeys:
    """Rows of local states to comparable keys: a mixed-radix int64, or the row's bytes."""

    def __init__(self, sizes: list[int]):
        space = 1
        for s in sizes:
            space *= max(s, 1)
        self.k = len(sizes)
        if space < (1 << KEY_BITS):
            strides, acc = [], 1
            for s in sizes:
                strides.append(acc)
                acc *= max(s, 1)
            self.strides = np.array(strides, dtype=np.int64)
        else:
            self.strides = None

    def __call__(self, rows: np.ndarray) -> np.ndarray:
        if self.strides is not None:
            return rows.astype(np.int64) @ self.strides
        rows = np.ascontiguousarray(rows, dtype=np.int32)
        return rows.view(np.dtype((np.void, 4 * self.k))).ravel()


def _successors(rows: np.ndarray, comps: Sequence[Automaton], moves) -> np.ndarray:
    """Every successor row of ``rows`` (with repetitions), by every event."""
    out = []
    for parts in moves:
        targets = []
        ok = np.ones(rows.shape[0], dtype=bool)
        for i, j in parts:
            t = comps[i].delta[rows[:, i], j]
            ok &= t >= 0
            targets.append(t)
        sel = np.flatnonzero(ok)
        if sel.size == 0:
            continue
        nxt = rows[sel]
        for (i, _), t in zip(parts, targets):
            nxt[:, i] = t[sel]
        out.append(nxt)
    if not out:
        return np.empty((0, rows.shape[1]), dtype=np.int32)
    return np.concatenate(out)


def _any_marked(rows: np.ndarray, marked: list[np.ndarray]) -> bool:
    """Whether some row is marked in every component."""
    hit = np.ones(rows.shape[0], dtype=bool)
    for i, m in enumerate(marked):
        hit &= m[rows[:, i]]
    return bool(hit.any())


def reaches_marked(components: Sequence[Automaton], state: Sequence[int], max_states: int,
                   deadline: float | None = None) -> bool | None:
    """Whether a state marked in every component is reachable from ``state`` in the product of ``components``.

    Parameters
    ----------
    components : sequence of Automaton
    state : sequence of int
        Local state indices, one per component, in the order of ``components``.
    max_states : int
        At most this many states are searched (including ``state``).
    deadline : float, optional
        ``time.monotonic()`` value after which the search stops.

    Returns
    -------
    bool or None
        True (a marked state is reachable), False (none is), None (a bound came first).

    Examples
    --------
    >>> from verifier.model.automaton import Automaton, ComponentKind, Event, EventKind
    >>> a = Automaton.from_transitions("A", ComponentKind.PLANT, [Event("go", EventKind.CONTROLLABLE)],
    ...                                ["s0", "s1"], "s0", [("s0", "go", "s1")], marked=["s1"])
    >>> reaches_marked([a], [0], 100), reaches_marked([a], [1], 100)
    (True, True)
    """
    comps = list(components)
    moves = _moves(comps)
    marked = [np.asarray(a.marked, dtype=bool) for a in comps]
    keys = RowKeys([a.n_states for a in comps])
    layer = np.array([list(state)], dtype=np.int32).reshape(1, len(comps))
    seen = keys(layer)
    while layer.shape[0]:
        if deadline is not None and time.monotonic() > deadline:
            return None
        if _any_marked(layer, marked):
            return True
        fresh_rows = []
        for lo in range(0, layer.shape[0], SLICE):
            rows = _successors(layer[lo : lo + SLICE], comps, moves)
            if rows.shape[0] == 0:
                continue
            k, first = np.unique(keys(rows), return_index=True)
            pos = np.searchsorted(seen, k)
            known = np.zeros(k.shape[0], dtype=bool)
            inside = pos < seen.shape[0]
            known[inside] = seen[pos[inside]] == k[inside]
            new = np.flatnonzero(~known)
            if new.size == 0:
                continue
            if seen.shape[0] + new.size > max_states:
                # (the new states are reachable all the same: a marked one among them still answers)
                return True if _any_marked(rows[first[new]], marked) else None
            fresh_rows.append(rows[first[new]])
            seen = np.sort(np.concatenate([seen, k[new]]), kind="stable")
        if not fresh_rows:
            return False
        layer = np.concatenate(fresh_rows)
    return False
