"""Compiled kernels (numba) for the backward half of a nonblocking check.

Idea
----
After the forward search, a nonblocking check builds predecessor lists of
the recorded edges (:class:`verifier.explicit.explore.ReverseGraph`) and runs
a backward breadth-first search from the marked states
(:func:`verifier.explicit.explore.backward`).  On numpy both are whole-array
passes: the lists come from sorting the edges packed as ``dst << 32 | src``
(about 20-40 ns an edge: agv's 168 million edges take 5-13 s), and each
backward layer gathers, masks and de-duplicates its predecessors in five
temporaries.  On agv the two together were a third of the CLI's time, which
the forward kernels (:mod:`verifier.explicit.kernel`) do not touch: that is
why the CLI showed less gain from numba than the forward search alone.

The kernels here do the same work in linear time:

* :func:`csr_from_packed`: a counting sort by target (count, prefix sum,
  scatter), then each list sorted in place (lists are short: a few entries).
  The result is exactly the numpy path's: ``indptr`` and the sorted lists,
  repeated predecessors kept.  Its passes (:func:`count_targets`,
  :func:`open_rows`, :func:`place_sources`) also place a compiled forward
  search's recorded chunks one by one, unsorted (no concatenation).
* :func:`backward_layer`: one backward layer, marking each new state once and
  writing it to the next frontier.  The set of states of every layer is the
  numpy path's (only their order in the frontier differs, which the result,
  a mask, does not show), so depth and progress counts are equal too.

Limitations: this module imports numba at import time; the caller
(:func:`verifier.explicit.explore.reverse_kernels`) imports it only when the
compiled path is chosen.  ``cache=True``: compiled once per machine, as the
forward kernels.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["csr_from_packed", "count_targets", "open_rows", "place_sources", "sort_rows", "backward_layer"]

_INSERTION = 32  # lists up to this length are sorted by insertion, longer ones by numpy's sort


@njit(cache=True, nogil=True)
def count_targets(packed, indptr):  # pragma: no cover - compiled
    """Count the edges ``dst << 32 | src`` of ``packed`` into ``indptr[dst + 1]`` (``indptr``: ``n + 1`` entries).

    The first pass of the counting sort; call it once per array of edges (a search's recorded chunks one by one)."""
    for e in range(packed.shape[0]):
        indptr[(packed[e] >> 32) + 1] += 1


@njit(cache=True, nogil=True)
def open_rows(indptr):  # pragma: no cover - compiled
    """Turn the counts into cursors: afterwards ``indptr[v + 1]`` is where row ``v`` starts.

    :func:`place_sources` then advances ``indptr[d + 1]`` past each edge into row ``d``, so that once
    every edge is placed ``indptr`` is the CSR's (row ``v`` is ``preds[indptr[v]:indptr[v + 1]]``): the
    cursors are the index itself, no cursor array (8 bytes a state: 200 MiB on agv)."""
    n = indptr.shape[0] - 1
    for v in range(n):
        indptr[v + 1] += indptr[v]
    for v in range(n, 0, -1):
        indptr[v] = indptr[v - 1]


@njit(cache=True, nogil=True)
def place_sources(packed, indptr, preds):  # pragma: no cover - compiled
    """Put each edge's ``src`` at row ``dst``'s cursor ``indptr[dst + 1]`` and advance it (rows in edge order)."""
    for e in range(packed.shape[0]):
        x = packed[e]
        d = x >> 32
        preds[indptr[d + 1]] = np.int32(x & 0xFFFFFFFF)
        indptr[d + 1] += 1


@njit(cache=True, nogil=True)
def sort_rows(indptr, preds):  # pragma: no cover - compiled
    """Sort each row in place (by insertion up to ``_INSERTION`` entries, else numpy's sort)."""
    for v in range(indptr.shape[0] - 1):
        a = indptr[v]
        b = indptr[v + 1]
        if b - a <= 1:
            continue
        if b - a <= _INSERTION:
            for i in range(a + 1, b):
                x = preds[i]
                j = i - 1
                while j >= a and preds[j] > x:
                    preds[j + 1] = preds[j]
                    j -= 1
                preds[j + 1] = x
        else:
            preds[a:b] = np.sort(preds[a:b])


@njit(cache=True, nogil=True)
def csr_from_packed(packed, n):  # pragma: no cover - compiled
    """``(indptr, preds)`` of edges packed as ``dst << 32 | src``: row ``v`` is ``preds[indptr[v]:indptr[v+1]]``,
    sorted ascending, a predecessor repeated once per edge."""
    indptr = np.zeros(n + 1, dtype=np.int64)
    count_targets(packed, indptr)
    open_rows(indptr)
    preds = np.empty(packed.shape[0], dtype=np.int32)
    place_sources(packed, indptr, preds)
    sort_rows(indptr, preds)
    return indptr, preds


@njit(cache=True, nogil=True)
def backward_layer(indptr, preds, frontier, seen, allowed, use_allowed, out):  # pragma: no cover - compiled
    """The states of the next backward layer: unseen (and allowed, with ``use_allowed``) predecessors of
    ``frontier``, each once.  They are marked in ``seen`` and written to ``out``; returns their number."""
    k = 0
    for i in range(frontier.shape[0]):
        f = frontier[i]
        for t in range(indptr[f], indptr[f + 1]):
            p = preds[t]
            if seen[p]:
                continue
            if use_allowed and not allowed[p]:
                continue
            seen[p] = True
            out[k] = p
            k += 1
    return k
