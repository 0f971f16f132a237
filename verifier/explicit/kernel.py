"""Compiled kernels (numba) for the hot loops of the explicit search.

Idea
----
The vectorised numpy search (:mod:`verifier.explicit.explore`,
:mod:`verifier.explicit.statespace`) pays for every BFS chunk a few dozen
whole-array passes per event and, in the state index, rounds of vectorised
probing with their temporaries.  The same work as plain loops compiled by
numba touches each successor once: for every event and frontier row the
participants' columns are read, the successor key is the source key plus the
participants' key deltas, and the key is looked up in (or inserted into) an
open-addressing table at once.  The kernels here are exactly that, and
nothing else: the search logic (layers, limits, monitors, admission, edges,
parents) stays in :func:`~verifier.explicit.explore.explore`, which calls
either these kernels or its numpy code for the same step.

Identical results
-----------------
Each kernel computes what the numpy step it replaces computes, in the same
order, so a search numbers its states alike on both paths and may even
change path between chunks:

* successors are listed event by event, frontier rows ascending;
* the state index gives a batch's new states consecutive ids in order of
  the *last* occurrence of each new key in the batch (the write race of the
  numpy index: the last writer wins), and batches of at most eight keys in
  order of the first occurrence (the numpy index's scalar path); the new
  state's parent is the row of that occurrence;
* the hash tables use the numpy index's hash functions (Fibonacci hashing
  for one word, the splitmix64 chain for several) and its linear probing, so
  a table filled by one path is read correctly by the other.

The one-pass kernel
-------------------
:func:`expand_chunk` does a whole chunk in one call, in the same order and
with the same result as the step kernels above (:func:`successors_word`,
:func:`insert_word` / :func:`insert_dense`, :func:`pack_reverse`,
:func:`new_states`): the successor keys go into scratch reused from chunk to
chunk, the look-ups prefetch the table slots (and, for the hash index, the
stored keys) of the keys 32 and 64 positions ahead (:func:`_prefetch`, LLVM's
``prefetch`` intrinsic: the look-ups are cache misses in tables larger than
the caches, and overlapping them is most of the gain), the winners of a batch
are numbered by one scan of their positions, and the new states' keys, rows,
parents and events and the reverse edges are written straight into the state
space's buffers: no per-successor arrays are allocated or copied, and nothing
goes back to Python per chunk.  Measured (``docs/benchmarks.md``): looking a
key up as soon as it is computed, row by row, was 4x slower than the listing
event by event, and a store whose address waits on a look-up (appending an
edge unless it is a self-loop) stalled the look-ups behind it, hence the
separate passes.  It applies to one-word keys without ``admit``, on one
thread; the step kernels remain for the rest.

``tests/explicit/test_kernel.py`` runs both paths on the Waters-like models
and on random automata (hypothesis) and compares state numbering, parents,
transitions, verdicts and counterexamples.

Compilation
-----------
The kernels are compiled on first use with ``cache=True``: numba stores the
machine code beside this file (``__pycache__``, or its user cache directory
when that is not writable) and later processes load it instead of compiling.
The first run on a machine pays the compilation (about 4 s of CPU for one
local-state dtype, see ``docs/benchmarks.md``).  Every process pays importing
numba and loading the cached code, 1-1.5 s of CPU and about 100 MiB, which is
why the search only turns to the kernels once it holds enough states
(:data:`verifier.explicit.explore.KERNEL_AFTER`).

The parallel kernels (``*_par``) split a batch's look-ups and a chunk's rows
over ``VERIFIER_THREADS`` threads (default 1: on the shared machine they lost).

Limitations: this module imports numba at import time; import it only through
:func:`verifier.explicit.statespace.kernels`, which falls back to numpy when
numba is missing or ``VERIFIER_KERNEL=numpy``.
"""

from __future__ import annotations

import os

import numpy as np
from llvmlite import ir
from numba import config, njit, prange, set_num_threads, types
from numba.core import cgutils
from numba.extending import intrinsic

from ..errors import SettingError

__all__ = [
    "insert_word", "insert_dense", "insert_words", "place_word", "place_words", "lookup_word",
    "successors_word", "successors_words", "new_states", "pack_reverse", "threads",
    "lookup_word_par", "lookup_dense_par", "successors_word_par", "enabled_counts", "expand_chunk",
]


THREADS_ENV = "VERIFIER_THREADS"
_THREADS: list[int] = []


def threads() -> int:
    """Threads of the parallel kernels: ``VERIFIER_THREADS`` (default 1: the serial kernels only).

    At most numba's ``NUMBA_NUM_THREADS`` (the cores).  One by default because on a shared machine
    the parallel kernels lost: with more runnable processes than cores, every chunk waits for its
    slowest thread (``docs/benchmarks.md``).
    """
    if not _THREADS:
        raw = os.environ.get(THREADS_ENV, "").strip() or "1"
        try:
            n = int(raw)
        except ValueError:
            raise SettingError(f"{THREADS_ENV}={raw!r}: expected a number of threads") from None
        n = max(1, min(n, int(config.NUMBA_NUM_THREADS)))
        if n > 1:
            set_num_threads(n)
        _THREADS.append(n)
    return _THREADS[0]

@intrinsic
def _prefetch(typingctx, arr, idx):
    """Ask the CPU to bring ``arr[idx]`` into the cache (LLVM's ``prefetch``; no effect on the result).

    The look-ups of a batch are random accesses to a table larger than the caches; prefetching the slots of
    the keys a few dozen positions ahead overlaps their misses (about 1.7x faster look-ups here).
    """
    sig = types.void(arr, idx)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [args[1]], wraparound=False)
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        builder.call(fn, [builder.bitcast(ptr, i8p), i32(0), i32(3), i32(1)])  # read, keep in all levels, data
        return context.get_dummy_value()

    return sig, codegen


_AHEAD = 32  # how many keys ahead the look-ups prefetch (two steps for the hash index: its slot, then its key)

_FIB = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


@njit(cache=True, nogil=True, inline="always")
def _shift(cap):
    """``64 - log2(cap)`` as uint64 (``cap`` a power of two)."""
    bits = 0
    c = cap
    while c > 1:
        c >>= 1
        bits += 1
    return np.uint64(64 - bits)


@njit(cache=True, nogil=True, inline="always")
def _home_word(k, shift):
    return np.int64((np.uint64(k) * _FIB) >> shift)


@njit(cache=True, nogil=True, inline="always")
def _hash_row(keys, i, nw):
    h = _FIB
    for w in range(nw):
        h ^= np.uint64(keys[i, w])
        h ^= h >> np.uint64(30)
        h *= _M1
        h ^= h >> np.uint64(27)
        h *= _M2
        h ^= h >> np.uint64(31)
    return h


@njit(cache=True, nogil=True)
def _finish(ids, is_new, last, npro, size, first_wins):
    """Number the ``npro`` provisional keys (markers ``-2 - j`` in ``ids``): new ids from ``size``.

    ``last[j]`` is the batch position that wins key ``j`` (its first or last occurrence); ids go in
    order of the winning positions, and ``last[j]`` is replaced by key ``j``'s final id.
    """
    n = ids.shape[0]
    if first_wins:  # provisional order is first-occurrence order
        for j in range(npro):
            is_new[last[j]] = True
            last[j] = size + j
    else:
        for j in range(npro):
            is_new[last[j]] = True
        c = 0
        for i in range(n):
            if is_new[i]:
                j = -2 - np.int64(ids[i])
                last[j] = size + c
                c += 1
    for i in range(n):
        t = ids[i]
        if t <= -2:
            ids[i] = last[-2 - np.int64(t)]


@njit(cache=True, nogil=True)
def insert_word(table, kbuf, size, keys, ids, is_new, first_wins, prefound):
    """Insert-or-look-up one-word ``keys`` in the hash ``table`` (ids of ``kbuf``); new states' count.

    ``table`` (int32, power-of-two length, -1 empty, at most half full after the batch) holds ids,
    ``kbuf`` the keys by id (``size`` stored).  Fills ``ids`` (int32) and ``is_new`` (bool, all False
    on entry); the new keys are not copied into ``kbuf`` (the caller appends ``keys[is_new]``).
    ``prefound``: ``ids`` already holds the stored keys' ids (:func:`lookup_word_par`), -1 elsewhere.
    """
    n = keys.shape[0]
    mask = table.shape[0] - 1
    shift = _shift(table.shape[0])
    pslot = np.empty(n, np.int64)
    last = np.empty(n, np.int64)
    npro = 0
    for i in range(n):
        if prefound and ids[i] >= 0:
            continue
        k = keys[i]
        s = _home_word(k, shift)
        while True:
            t = table[s]
            if t == -1:
                table[s] = -2 - npro
                pslot[npro] = s
                last[npro] = i
                ids[i] = -2 - npro
                npro += 1
                break
            if t >= 0:
                if kbuf[t] == k:
                    ids[i] = t
                    break
            else:
                j = -2 - np.int64(t)
                if keys[last[j]] == k:
                    if not first_wins:
                        last[j] = i
                    ids[i] = t
                    break
            s = (s + 1) & mask
    if npro == 0:
        return 0
    _finish(ids, is_new, last, npro, size, first_wins)
    for j in range(npro):
        table[pslot[j]] = last[j]
    return npro


@njit(cache=True, nogil=True)
def lookup_word(table, kbuf, keys, ids):
    """Ids of one-word ``keys`` (-1 where absent)."""
    mask = table.shape[0] - 1
    shift = _shift(table.shape[0])
    for i in range(keys.shape[0]):
        k = keys[i]
        s = _home_word(k, shift)
        while True:
            t = table[s]
            if t < 0:
                ids[i] = -1
                break
            if kbuf[t] == k:
                ids[i] = t
                break
            s = (s + 1) & mask


@njit(cache=True, nogil=True)
def place_word(table, kbuf, n):
    """Put the stored ids ``0 .. n-1`` (distinct keys ``kbuf``) into an empty ``table``."""
    mask = table.shape[0] - 1
    shift = _shift(table.shape[0])
    for t in range(n):
        s = _home_word(kbuf[t], shift)
        while table[s] != -1:
            s = (s + 1) & mask
        table[s] = t


@njit(cache=True, nogil=True)
def insert_words(table, stored, size, keys, ids, is_new, first_wins):
    """:func:`insert_word` for keys of several words (``stored``: keys by id, rows ``0 .. size-1``).

    The new keys are not copied into ``stored`` (the caller appends ``keys[is_new]``).
    """
    n, nw = keys.shape
    mask = np.uint64(table.shape[0] - 1)
    pslot = np.empty(n, np.int64)
    last = np.empty(n, np.int64)
    npro = 0
    for i in range(n):
        s = np.int64(_hash_row(keys, i, nw) & mask)
        while True:
            t = table[s]
            if t == -1:
                table[s] = -2 - npro
                pslot[npro] = s
                last[npro] = i
                ids[i] = -2 - npro
                npro += 1
                break
            if t >= 0:
                eq = True
                for w in range(nw):
                    if stored[t, w] != keys[i, w]:
                        eq = False
                        break
                if eq:
                    ids[i] = t
                    break
            else:
                j = -2 - np.int64(t)
                r = last[j]
                eq = True
                for w in range(nw):
                    if keys[r, w] != keys[i, w]:
                        eq = False
                        break
                if eq:
                    if not first_wins:
                        last[j] = i
                    ids[i] = t
                    break
            s = (s + 1) & np.int64(mask)
    if npro == 0:
        return 0
    _finish(ids, is_new, last, npro, size, first_wins)
    for j in range(npro):
        table[pslot[j]] = last[j]
    return npro


@njit(cache=True, nogil=True)
def place_words(table, stored, n):
    """:func:`place_word` for keys of several words."""
    nw = stored.shape[1]
    mask = np.uint64(table.shape[0] - 1)
    for t in range(n):
        s = np.int64(_hash_row(stored, t, nw) & mask)
        while table[s] != -1:
            s = (s + 1) & np.int64(mask)
        table[s] = t


@njit(cache=True, nogil=True)
def insert_dense(dmap, size, keys, ids, is_new, first_wins, prefound):
    """Insert-or-look-up one-word ``keys`` in a dense map (``dmap[key]`` = id + 1, 0 absent)."""
    n = keys.shape[0]
    last = np.empty(n, np.int64)
    npro = 0
    for i in range(n):
        if prefound and ids[i] >= 0:
            continue
        k = keys[i]
        t = dmap[k]
        if t > 0:
            ids[i] = t - 1
        elif t == 0:
            dmap[k] = -1 - npro
            last[npro] = i
            ids[i] = -2 - npro
            npro += 1
        else:
            j = -1 - np.int64(t)
            if not first_wins:
                last[j] = i
            ids[i] = -2 - j
    if npro == 0:
        return 0
    _finish(ids, is_new, last, npro, size, first_wins)
    for i in range(n):
        if is_new[i]:
            dmap[keys[i]] = ids[i] + 1
    return npro


@intrinsic
def _ctz(typingctx, m):
    """The number of trailing zero bits of the uint64 ``m`` (non-zero): one ``tzcnt`` (LLVM's ``cttz``)."""
    sig = types.int64(m)

    def codegen(context, builder, signature, args):
        return builder.cttz(args[0], ir.IntType(1)(1))  # (undefined for 0: never asked)

    return sig, codegen


@njit(cache=True, nogil=True, inline="always")
def _low_bit(m):
    """Index of the lowest set bit of the uint64 ``m`` (non-zero)."""
    return _ctz(m)


@njit(cache=True, nogil=True)
def _enabled(L, base, coff, dis, all_ev, en, counts):
    """Enabled-event bit sets of the rows ``base`` into ``en`` (rows x words); per-event counts."""
    nb = base.shape[0]
    k = L.shape[1]
    nwe = all_ev.shape[0]
    if nwe == 1:  # at most 64 events: the bit set in a register (en and dis may alias for the compiler)
        a0 = all_ev[0]
        for bi in range(nb):
            r = base[bi]
            m = a0
            for c in range(k):
                m &= ~dis[coff[c] + np.int64(L[r, c]), 0]
            en[bi, 0] = m
            while m:
                counts[_low_bit(m)] += 1
                m &= m - np.uint64(1)
        return
    for bi in range(nb):
        r = base[bi]
        for w in range(nwe):
            en[bi, w] = all_ev[w]
        for c in range(k):
            o = coff[c] + np.int64(L[r, c])
            for w in range(nwe):
                en[bi, w] &= ~dis[o, w]
        for w in range(nwe):
            m = en[bi, w]
            while m:
                counts[w * 64 + _low_bit(m)] += 1
                m &= m - np.uint64(1)


@njit(cache=True, nogil=True)
def successors_word(L, K, base, coff, dis, all_ev, ev_ptr, pcomp, poff, dks, counts):
    """Enabled (row, event) pairs of a chunk and their successor keys, event by event.

    ``L`` (n, k) local rows, ``K`` their one-word keys, ``base`` the rows to expand (ascending).
    ``dis[coff[c] + state]`` is the bit set (``all_ev.shape[0]`` words) of the events component ``c``
    has and disables in ``state``; ``all_ev`` the bit set of all events.  Event ``j``'s participants
    are ``q`` in ``ev_ptr[j] .. ev_ptr[j+1]``: component ``pcomp[q]``, with key delta
    ``dks[poff[q] + state]``.  Returns ``(rows, keys)`` in the numpy path's order (event by event,
    rows ascending); ``counts[j]`` gets event ``j``'s number.
    """
    nb = base.shape[0]
    nwe = all_ev.shape[0]
    en = np.empty((nb, nwe), np.uint64)
    _enabled(L, base, coff, dis, all_ev, en, counts)
    n_events = counts.shape[0]
    pos = np.empty(n_events, np.int64)
    m = 0
    for j in range(n_events):
        pos[j] = m
        m += counts[j]
    rows = np.empty(m, np.int32)
    out = np.empty(m, np.int64)
    _fill_block(L, K, base, 0, nb, en, ev_ptr, pcomp, poff, dks, pos, rows, out)  # the whole chunk, one block
    return rows, out


@njit(cache=True, nogil=True)
def successors_words(L, K, base, coff, dis, all_ev, ev_ptr, pcomp, pword, poff, dks, counts):
    """:func:`successors_word` for keys of several words (``pword[q]``: the word of participant ``q``)."""
    nb = base.shape[0]
    nwe = all_ev.shape[0]
    nw = K.shape[1]
    en = np.empty((nb, nwe), np.uint64)
    _enabled(L, base, coff, dis, all_ev, en, counts)
    n_events = counts.shape[0]
    pos = np.empty(n_events, np.int64)
    m = 0
    for j in range(n_events):
        pos[j] = m
        m += counts[j]
    rows = np.empty(m, np.int32)
    out = np.empty((m, nw), np.int64)
    for bi in range(nb):
        r = base[bi]
        for w in range(nwe):
            e = en[bi, w]
            while e:
                j = w * 64 + _low_bit(e)
                e &= e - np.uint64(1)
                i = pos[j]
                for x in range(nw):
                    out[i, x] = K[r, x]
                for q in range(ev_ptr[j], ev_ptr[j + 1]):
                    out[i, pword[q]] += dks[poff[q] + np.int64(L[r, pcomp[q]])]
                rows[i] = r
                pos[j] = i + 1
    return rows, out


@njit(cache=True, nogil=True)
def new_states(L, rows, counts, is_new, n_new, ev_ptr, pcomp, poff, cols, offset):
    """Local rows, parents (``rows + offset``) and events of the new states, in batch order."""
    k = L.shape[1]
    Ln = np.empty((n_new, k), L.dtype)
    par = np.empty(n_new, np.int32)
    pev = np.empty(n_new, np.int32)
    i = 0
    c = 0
    for j in range(counts.shape[0]):
        for _ in range(counts[j]):
            if is_new[i]:
                r = rows[i]
                for x in range(k):
                    Ln[c, x] = L[r, x]
                for q in range(ev_ptr[j], ev_ptr[j + 1]):
                    p = pcomp[q]
                    Ln[c, p] = cols[poff[q] + np.int64(L[r, p])]
                par[c] = r + offset
                pev[c] = j
                c += 1
            i += 1
    return Ln, par, pev


@njit(cache=True, nogil=True)
def pack_reverse(ids, rows, offset):
    """Edges ``dst << 32 | src`` (``src = rows + offset``), self-loops left out."""
    n = ids.shape[0]
    m = 0
    for i in range(n):
        if ids[i] != rows[i] + offset:
            m += 1
    out = np.empty(m, np.int64)
    m = 0
    for i in range(n):
        src = np.int64(rows[i]) + offset
        if ids[i] != src:
            out[m] = (np.int64(ids[i]) << 32) | src
            m += 1
    return out


# -- the second core: read-only look-ups and successor blocks in parallel (same results) -------------------------

@njit(cache=True, nogil=True, parallel=True)
def lookup_word_par(table, kbuf, keys, ids):
    """:func:`lookup_word` over the threads (the table is only read)."""
    mask = table.shape[0] - 1
    shift = _shift(table.shape[0])
    for i in prange(keys.shape[0]):
        k = keys[i]
        s = _home_word(k, shift)
        t = table[s]
        while t >= 0 and kbuf[t] != k:
            s = (s + 1) & mask
            t = table[s]
        ids[i] = t if t >= 0 else -1


@njit(cache=True, nogil=True, parallel=True)
def lookup_dense_par(dmap, keys, ids):
    """Ids of one-word ``keys`` in a dense map, over the threads (-1 where absent)."""
    for i in prange(keys.shape[0]):
        ids[i] = dmap[keys[i]] - 1


@njit(cache=True, nogil=True)
def _fill_block(L, K, base, lo, hi, en, ev_ptr, pcomp, poff, dks, pos, rows, out):
    nwe = en.shape[1]
    for bi in range(lo, hi):
        r = base[bi]
        kr = K[r]
        for w in range(nwe):
            e = en[bi, w]
            while e:
                j = w * 64 + _low_bit(e)
                e &= e - np.uint64(1)
                key = kr
                for q in range(ev_ptr[j], ev_ptr[j + 1]):
                    key += dks[poff[q] + np.int64(L[r, pcomp[q]])]
                i = pos[j]
                rows[i] = r
                out[i] = key
                pos[j] = i + 1


@njit(cache=True, nogil=True, parallel=True)
def successors_word_par(L, K, base, coff, dis, all_ev, ev_ptr, pcomp, poff, dks, counts, nblocks):
    """:func:`successors_word` over ``nblocks`` blocks of rows in parallel (the same output).

    Each block counts its successors per event; event ``j``'s output is block 0's rows, then
    block 1's, ..., i.e. rows ascending as in the serial kernel.
    """
    nb = base.shape[0]
    nwe = all_ev.shape[0]
    n_events = counts.shape[0]
    en = np.empty((nb, nwe), np.uint64)
    bc = np.zeros((nblocks, n_events), np.int64)
    for t in prange(nblocks):
        lo = t * nb // nblocks
        hi = (t + 1) * nb // nblocks
        _enabled(L, base[lo:hi], coff, dis, all_ev, en[lo:hi], bc[t])
    pos = np.empty((nblocks, n_events), np.int64)
    m = 0
    for j in range(n_events):
        counts[j] = 0
        for t in range(nblocks):
            pos[t, j] = m
            m += bc[t, j]
            counts[j] += bc[t, j]
    rows = np.empty(m, np.int32)
    out = np.empty(m, np.int64)
    for t in prange(nblocks):
        lo = t * nb // nblocks
        hi = (t + 1) * nb // nblocks
        _fill_block(L, K, base, lo, hi, en, ev_ptr, pcomp, poff, dks, pos[t].copy(), rows, out)
    return rows, out



# -- one chunk in one pass: successors, state index, edges and new states (no intermediate key arrays) -----------

@njit(cache=True, nogil=True)
def enabled_counts(L, base, coff, dis, all_ev, en, counts):
    """The enabled-event bit sets of the rows ``base`` into ``en`` (rows x words) and per-event counts; their sum."""
    _enabled(L, base, coff, dis, all_ev, en, counts)
    m = 0
    for j in range(counts.shape[0]):
        m += counts[j]
    return m


@njit(cache=True, nogil=True)
def expand_chunk(L, K, base, a, en, counts, ev_ptr, pcomp, poff, cols, dks, first_wins,
                 dense, dmap, table, kbuf, size, lbuf, pbuf, ebuf, record, edges, n_edges,
                 kb, rb, ids, win, pslot, last):
    """Expand a chunk in one pass: look up or insert every successor, record edges and new states.

    ``L``, ``K``: the chunk's local rows and one-word keys; ``base`` the rows to expand (ascending), ``en`` and
    ``counts`` their enabled events and the per-event counts (:func:`enabled_counts`).  The state index is
    ``dmap`` (``dense``: ``dmap[key]`` = id + 1, 0 absent) or the hash ``table`` of ids (-1 empty, room for
    every successor at load 1/2) over ``kbuf``, the keys by id (``size`` stored).  The new states' keys,
    local rows, parents (row + ``a``) and events are written at ``size ..`` of ``kbuf``, ``lbuf``, ``pbuf``,
    ``ebuf``; with ``record``, the edges ``dst << 32 | src`` (self-loops left out, in no particular order) at
    ``edges[n_edges ..]``.  Scratch, of at least the successor count ``m``, reused from chunk to chunk:
    ``kb`` (int64), ``rb``, ``ids`` (int32), ``pslot``, ``last`` (int64) and ``win`` (int32, all zero on
    entry and on return).  Returns ``(new states, edges end)``.

    The result is the numpy path's, step for step: the successors are listed event by event, rows ascending
    (:func:`successors_word`), inserted in that order (:func:`insert_word`, :func:`insert_dense`: new ids in
    order of each new key's last occurrence, or with ``first_wins`` its first), and the new states' rows
    written as :func:`new_states` does; only nothing is allocated, and the keys, ids and rows of the
    successors never leave this function.
    """
    nb = base.shape[0]
    k = L.shape[1]
    n_events = counts.shape[0]
    # 1. the successor keys, event by event (rows ascending within an event: the look-ups of an event then
    #    meet stored states in id order, which keeps the key store's cache lines warm)
    pos = np.empty(n_events + 1, np.int64)
    m = 0
    for j in range(n_events):
        pos[j] = m
        m += counts[j]
    pos[n_events] = m
    _fill_block(L, K, base, 0, nb, en, ev_ptr, pcomp, poff, dks, pos, rb, kb)
    # 2. look-up or provisional insert (markers: -1 - p in the dense map, -2 - p in the hash table); ``ids``
    #    gets the stored id or -2 - p.  (No other store depends on a look-up here: a store whose address waits
    #    for a cache miss, such as appending an edge unless it is a self-loop, stalls the look-ups behind it.)
    mask = table.shape[0] - 1
    shift = _shift(max(table.shape[0], 1))
    npro = 0
    for i in range(m):
        if dense:
            if i + _AHEAD < m:
                _prefetch(dmap, kb[i + _AHEAD])
        else:
            if i + 2 * _AHEAD < m:
                _prefetch(table, _home_word(kb[i + 2 * _AHEAD], shift))
            if i + _AHEAD < m:
                t = table[_home_word(kb[i + _AHEAD], shift)]
                if t >= 0:
                    _prefetch(kbuf, t)
        key = kb[i]
        if dense:
            t = dmap[key]
            if t > 0:
                ids[i] = t - 1
            elif t == 0:
                dmap[key] = -1 - npro
                last[npro] = i
                ids[i] = -2 - npro
                npro += 1
            else:
                if not first_wins:
                    last[-1 - np.int64(t)] = i
                ids[i] = t - 1
        else:
            s = _home_word(key, shift)
            while True:
                t = table[s]
                if t == -1:
                    table[s] = -2 - npro
                    pslot[npro] = s
                    last[npro] = i
                    ids[i] = -2 - npro
                    npro += 1
                    break
                if t >= 0:
                    if kbuf[t] == key:
                        ids[i] = t
                        break
                elif kb[last[-2 - np.int64(t)]] == key:
                    if not first_wins:
                        last[-2 - np.int64(t)] = i
                    ids[i] = t
                    break
                s = (s + 1) & mask
    ne = n_edges
    if npro == 0:
        if record:
            for i in range(m):
                src = np.int64(rb[i]) + a
                if ids[i] != src:
                    edges[ne] = (np.int64(ids[i]) << 32) | src
                    ne += 1
        return 0, ne
    # 3. new ids in order of the winning positions; the new states' keys, rows, parents and events
    for p in range(npro):
        win[last[p]] = p + 1
    c = 0
    j = 0
    for i in range(m):
        if win[i]:
            while i >= pos[j]:  # (pos[j] is now the end of event j's successors)
                j += 1
            p = win[i] - 1
            win[i] = 0
            nid = size + c
            c += 1
            last[p] = nid
            key = kb[i]
            if dense:
                dmap[key] = nid + 1
            else:
                table[pslot[p]] = nid
            kbuf[nid] = key
            r = rb[i]
            for x in range(k):
                lbuf[nid, x] = L[r, x]
            for q in range(ev_ptr[j], ev_ptr[j + 1]):
                cc = pcomp[q]
                lbuf[nid, cc] = cols[poff[q] + np.int64(L[r, cc])]
            pbuf[nid] = r + a
            ebuf[nid] = j
            if c == npro:
                break
    # 4. the edges, self-loops left out
    if record:
        for i in range(m):
            t = np.int64(ids[i])
            if t < 0:
                t = last[-2 - t]
            src = np.int64(rb[i]) + a
            if t != src:
                edges[ne] = (t << 32) | src
                ne += 1
    return npro, ne


