"""Compact state encoding and vectorised state indexes for explicit search.

Idea
----
A state of a product of ``k`` components is a vector of local state indices.
:class:`Layout` packs it into ``W`` signed 64-bit words by mixed radix: the
components are grouped greedily into words whose radix product stays below
2^62, and a component's value is ``(word // stride) % size``.  There is no
width limit: 70 components need two words, 700 need twenty.  When one word
suffices the key *is* a dense index into the full product space.

A *state index* maps keys to consecutive state ids (0, 1, 2, ... in the order
of insertion, which is BFS order for the explorer) and answers batched
``insert`` and ``lookup`` calls without a Python loop per state:

* :class:`DenseIndex` - one word and a product space of at most
  ``DENSE_LIMIT`` slots: an ``int32`` array over the whole space (fastest;
  engine-notes: about 1.2M states/s end to end for the search using it).
* :class:`AdaptiveIndex` - one word and a larger space (up to
  ``DENSE_LIMIT``): a hash index that moves to the dense map once that costs
  no more memory than the hash table and keys.
* :class:`HashIndex` - any number of words: open addressing with linear
  probing in an ``int32`` table of ids, load factor at most 1/2, keys kept in
  an id-ordered array.  Batches are inserted by rounds of vectorised probing;
  slot conflicts inside a batch are settled by a write race (every contender
  writes a marker, the one read back wins, the others keep probing and see
  the winner's key).  Keys are always compared whole, so a hash collision can
  cost time but never merge two different states.

Both assign new ids in order of the winning position in the batch, and report
which batch entries were new.  An index whose ``kernel`` attribute is set
(:func:`kernels`) does the same with the compiled loops of
:mod:`verifier.explicit.kernel` (one pass over the batch, same ids; the
explorer sets it on large searches).  Limitations: ids are ``int32`` (at most
2^31 - 1 states); the hash table doubles when half full, so its peak memory
is 8 bytes a state for the table plus 8W for the keys.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import SettingError

__all__ = ["Layout", "DenseIndex", "HashIndex", "AdaptiveIndex", "make_index", "Growable", "DENSE_EAGER", "DENSE_LIMIT",
           "kernels", "KERNEL_ENV", "SMALL_BATCH"]

DENSE_LIMIT = 1 << 27  # slots (512 MiB of int32) for the dense index
DENSE_EAGER = 1 << 24  # slots (64 MiB of int32): up to here the dense index is taken at once, beyond it adaptively
_SMALL = 8  # batches up to this size take the scalar path of DenseIndex (same result, less overhead)
SMALL_BATCH = _SMALL  # (their new states are numbered in order of first occurrence, the others' of last occurrence)
_PARALLEL = 1 << 15  # batches of at least this many keys are looked up by all threads first (compiled kernels)
_WORD_CAP = 1 << 62
_FIB = np.uint64(0x9E3779B97F4A7C15)  # 2^64 / golden ratio (Fibonacci hashing of one-word keys)
MAX_STATES = (1 << 31) - 2


#: how much :class:`Growable` multiplies its capacity by when full.  4 rather than 2: each growth copies
#: the stored rows, and the forward search of agv (25.7 million states) spent 0.86 s in those copies when
#: doubling; the slack costs address space only (its pages are never written until rows are stored)
_GROWTH = 4


class Growable:
    """An append-only numpy array with amortised growth by :data:`_GROWTH` (rows of fixed shape)."""

    __slots__ = ("_buf", "_n")

    def __init__(self, row_shape: tuple[int, ...], dtype, capacity: int = 1024):
        self._buf = np.empty((max(capacity, 16),) + tuple(row_shape), dtype=dtype)
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def append(self, rows: np.ndarray) -> None:
        m = rows.shape[0]
        if m == 0:
            return
        self.reserve(m)[self._n : self._n + m] = rows
        self._n += m

    def view(self) -> np.ndarray:
        return self._buf[: self._n]

    def reserve(self, m: int) -> np.ndarray:
        """The buffer, with room for ``m`` more rows after the ``len(self)`` stored (fill them, then :meth:`commit`)."""
        need = self._n + m
        if need > self._buf.shape[0]:
            cap = self._buf.shape[0]
            while cap < need:
                cap *= _GROWTH
            new = np.empty((cap,) + self._buf.shape[1:], dtype=self._buf.dtype)
            new[: self._n] = self._buf[: self._n]
            self._buf = new
        return self._buf

    def commit(self, m: int) -> None:
        """Count ``m`` more rows as stored (written into the buffer of :meth:`reserve`)."""
        self._n += m

    @property
    def nbytes(self) -> int:
        """Bytes of the stored rows: the slack past them is address space never written (``np.empty`` of a
        large buffer maps its pages only when they are first touched), so it is not counted."""
        return self._n * (self._buf.nbytes // max(self._buf.shape[0], 1))

    def trim(self) -> np.ndarray:
        """Return a compact copy and release the slack."""
        out = self._buf[: self._n].copy()
        self._buf = out
        return out


class Layout:
    """Mixed-radix packing of ``k`` local states into ``n_words`` int64 words.

    Parameters
    ----------
    sizes : sequence of int
        Number of states of each component (each at least 1).
    """

    def __init__(self, sizes):
        sizes = [max(int(s), 1) for s in sizes]
        self.sizes = np.array(sizes, dtype=np.int64)
        self.k = len(sizes)
        word = np.zeros(self.k, dtype=np.int64)
        stride = np.ones(self.k, dtype=np.int64)
        w, cap = 0, 1
        for c, n in enumerate(sizes):
            if n >= _WORD_CAP:
                raise ValueError("component too large to encode")
            if cap * n >= _WORD_CAP:
                w, cap = w + 1, 1
            word[c], stride[c] = w, cap
            cap *= n
        self.word = word
        self.stride = stride
        self.n_words = int(w + 1) if self.k else 1
        self.space = int(np.prod([float(s) for s in sizes])) if self.k else 1
        self.space_exact = cap if self.n_words == 1 else None
        self._groups = [np.flatnonzero(word == i) for i in range(self.n_words)]

    def encode(self, local: np.ndarray) -> np.ndarray:
        """Keys, shape ``(n, n_words)`` int64, of local-state rows ``(n, k)``."""
        n = local.shape[0]
        keys = np.zeros((n, self.n_words), dtype=np.int64)
        for w, comps in enumerate(self._groups):
            if comps.size:
                keys[:, w] = local[:, comps].astype(np.int64) @ self.stride[comps]
        return keys

    def decode(self, keys: np.ndarray, dtype=np.int32) -> np.ndarray:
        """Local-state rows ``(n, k)`` of keys ``(n, n_words)``."""
        out = np.empty((keys.shape[0], self.k), dtype=dtype)
        for c in range(self.k):
            out[:, c] = (keys[:, self.word[c]] // self.stride[c]) % self.sizes[c]
        return out


KERNEL_ENV = "VERIFIER_KERNEL"  # numpy | numba | auto (default): which implementation runs the hot loops
_KERNELS: dict = {}


def kernel_mode() -> str:
    """The value of ``VERIFIER_KERNEL``: ``"numpy"``, ``"numba"`` or ``"auto"`` (unset or empty)."""
    mode = os.environ.get(KERNEL_ENV, "").strip().lower() or "auto"
    if mode not in ("numpy", "numba", "auto"):
        raise SettingError(f"{KERNEL_ENV}={mode!r}: expected numpy, numba or auto")
    return mode


def kernels():
    """The compiled kernels (:mod:`verifier.explicit.kernel`), or None where the numpy code runs.

    ``VERIFIER_KERNEL=numpy``: None.  ``numba``: the kernels, and a :class:`~verifier.errors.SettingError` naming the
    variable when numba cannot be imported.  ``auto`` (default): the kernels if numba imports,
    else None.  numba is imported on the first call only (about 0.3 s of CPU), never at start-up.
    """
    mode = kernel_mode()
    if mode == "numpy":
        return None
    if mode not in _KERNELS:
        try:
            from . import kernel as mod
        except ImportError as exc:
            if mode == "numba":
                raise SettingError(f"{KERNEL_ENV}=numba but numba cannot be imported ({exc}); install it with "
                                   "pip install -e '.[fast]', or unset the variable") from exc
            mod = None
        _KERNELS[mode] = mod
    return _KERNELS[mode]


def _hash(keys: np.ndarray) -> np.ndarray:
    """64-bit mix of multiword keys (splitmix64 finaliser per word)."""
    k = keys.view(np.uint64)
    h = np.full(k.shape[0], 0x9E3779B97F4A7C15, dtype=np.uint64)
    with np.errstate(over="ignore"):
        for w in range(k.shape[1]):
            h ^= k[:, w]
            h ^= h >> np.uint64(30)
            h *= np.uint64(0xBF58476D1CE4E5B9)
            h ^= h >> np.uint64(27)
            h *= np.uint64(0x94D049BB133111EB)
            h ^= h >> np.uint64(31)
    return h


class _Index:
    """What both indexes share: the id-ordered key store, and the optional compiled kernels."""

    _keys: Growable
    kernel = None  # the module of :func:`kernels`: inserts and look-ups run compiled (same results)

    @property
    def size(self) -> int:
        """Number of states stored (ids are ``0 .. size - 1``)."""
        return len(self._keys)

    @property
    def keys(self) -> np.ndarray:
        """Keys of all states, in id order, shape ``(size, n_words)``."""
        return self._keys.view()

    def word_tables(self, m: int):
        """The arrays the one-pass kernel (:func:`verifier.explicit.kernel.expand_chunk`) updates, or None.

        ``(dense, dmap, table, kbuf)`` with room for ``m`` more states (the hash table then at most half
        full): the dense map or the hash table of ids, and the one-word keys by id.  The caller writes the
        new states' keys at ``kbuf[size ..]``, then calls :meth:`word_commit`.  None where the kernel does
        not apply (keys of several words, or ``m`` more states could pass the id limit): use :meth:`insert`.
        """
        return None

    def word_commit(self, m: int) -> None:
        """Count the ``m`` new states the kernel wrote into the arrays of :meth:`word_tables`."""
        raise NotImplementedError


_NO_TABLE = np.full(1, -1, dtype=np.int32)  # the table argument of a dense index's kernel call (never read)


class DenseIndex(_Index):
    """State index over a one-word key space of at most :data:`DENSE_LIMIT` slots.

    The map holds ``id + 1`` per key (0: absent) in a zero-filled array, which
    the operating system provides lazily: only the pages holding reached
    states take memory (a sparse reachable set in a large space costs little).
    """

    def __init__(self, space: int):
        self._map = np.zeros(space, dtype=np.int32)
        self._keys = Growable((1,), np.int64)

    @property
    def nbytes(self) -> int:
        return self._map.nbytes + self._keys.nbytes

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        ids = self._map[keys[:, 0]]
        ids -= 1
        return ids

    def insert(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if self.kernel is not None:
            return self._insert_kernel(keys)
        if keys.shape[0] <= _SMALL:
            return self._insert_small(keys)
        k = keys[:, 0]
        m = self._map
        v = m[k]
        is_new = np.zeros(k.shape[0], dtype=bool)
        pos = np.flatnonzero(v == 0)
        if pos.size == 0:
            v -= 1
            return v, is_new
        kn = k[pos]
        marker = -1 - np.arange(kn.shape[0], dtype=np.int32)
        m[kn] = marker  # a write race: the last writer of a key wins (its last occurrence)
        win = m[kn] == marker
        nw = int(np.count_nonzero(win))
        size = self.size
        if size + nw > MAX_STATES:
            raise OverflowError("more than 2^31 states")
        m[kn[win]] = np.arange(size + 1, size + 1 + nw, dtype=np.int32)
        v[pos] = m[kn]
        v -= 1
        is_new[pos[win]] = True
        self._keys.append(kn[win, None])
        return v, is_new

    def word_tables(self, m: int):
        if self.size + m > MAX_STATES:
            return None
        return True, self._map, _NO_TABLE, self._keys.reserve(m).reshape(-1)

    def word_commit(self, m: int) -> None:
        self._keys.commit(m)

    def _insert_kernel(self, keys):
        n = keys.shape[0]
        k = np.ascontiguousarray(keys[:, 0], dtype=np.int64)
        ids = np.empty(n, dtype=np.int32)
        is_new = np.zeros(n, dtype=bool)
        if self.size + n > MAX_STATES and self.size + int(np.unique(k).size) > MAX_STATES:
            raise OverflowError("more than 2^31 states")
        pre = n >= _PARALLEL and self.kernel.threads() > 1
        if pre:
            self.kernel.lookup_dense_par(self._map, k, ids)
        nn = self.kernel.insert_dense(self._map, self.size, k, ids, is_new, n <= _SMALL, pre)
        if nn:
            self._keys.append(k[is_new, None])
        return ids, is_new

    def _insert_small(self, keys):
        """Scalar path for tiny batches (deep, thin searches): new ids in order of first occurrence."""
        m = self._map
        ids = np.empty(keys.shape[0], dtype=np.int32)
        is_new = np.zeros(keys.shape[0], dtype=bool)
        fresh = []
        for i, k in enumerate(keys[:, 0].tolist()):
            v = int(m[k]) - 1
            if v < 0:
                v = self.size + len(fresh)
                if v > MAX_STATES:
                    raise OverflowError("more than 2^31 states")
                m[k] = v + 1
                fresh.append(k)
                is_new[i] = True
            ids[i] = v
        if fresh:
            self._keys.append(np.array(fresh, dtype=np.int64)[:, None])
        return ids, is_new


class HashIndex(_Index):
    """State index for keys of any width: vectorised open addressing.

    One-word keys (every layout of at most 2^62 states, i.e. every benchmark
    model) take :meth:`_insert_word`: one probe per key answers the common
    case (the key is stored at its home slot), the misses are resolved by
    read-only probing, and only the keys found absent race for slots.
    Several words take :meth:`_insert_words` (the general rounds).
    """

    def __init__(self, n_words: int, capacity: int = 1 << 16):
        cap = 1 << max(4, int(capacity - 1).bit_length())
        self.n_words = n_words
        self._table = np.full(cap, -1, dtype=np.int32)
        self._keys = Growable((n_words,), np.int64)
        if n_words == 1:
            # one-word keys by id, with a sentinel -1 at position -1 (``_kbuf[-1]``: no key is negative),
            # so that ``_kbuf[table[slot]]`` is safe for empty slots (-1)
            self._kbuf = np.full(1024, -1, dtype=np.int64)

    @property
    def keys(self) -> np.ndarray:
        if self.n_words == 1:
            return self._kbuf[: self._n1, None]
        return self._keys.view()

    @property
    def size(self) -> int:
        return self._n1 if self.n_words == 1 else len(self._keys)

    _n1 = 0

    @property
    def nbytes(self) -> int:
        return self._table.nbytes + (self._kbuf.nbytes if self.n_words == 1 else self._keys.nbytes)

    def _slots(self, keys: np.ndarray) -> np.ndarray:
        """Home slots of ``keys`` (``(n, n_words)``, or one-word keys as a 1-D array)."""
        bits = self._table.shape[0].bit_length() - 1
        if keys.ndim == 1:  # Fibonacci hashing: the top bits of key * 2^64/phi
            with np.errstate(over="ignore"):
                h = keys.view(np.uint64) * _FIB
            h >>= np.uint64(64 - bits)
            return h.view(np.int64)
        return (_hash(keys) & np.uint64((1 << bits) - 1)).astype(np.int64)

    def _grow(self, need: int) -> None:
        cap = self._table.shape[0]
        if need * 2 <= cap:
            return
        while need * 2 > cap:
            cap *= 2
        self._table = np.full(cap, -1, dtype=np.int32)
        if self.kernel is not None:
            if self.n_words == 1:
                self.kernel.place_word(self._table, self._kbuf, self._n1)
            else:
                self.kernel.place_words(self._table, self._keys.view(), self.size)
            return
        self._place(np.arange(self.size, dtype=np.int32))

    def _place(self, ids: np.ndarray) -> None:
        """Put known-distinct stored ids into the table."""
        mask = np.int64(self._table.shape[0] - 1)
        stored = self.keys
        slot = self._slots(stored[ids, 0] if self.n_words == 1 else stored[ids])
        todo = np.arange(ids.shape[0])
        while todo.size:
            s = slot[todo]
            free = self._table[s] == -1
            cand = todo[free]
            self._table[slot[cand]] = ids[cand]
            won = np.zeros(todo.shape[0], dtype=bool)
            won[free] = self._table[slot[cand]] == ids[cand]
            todo = todo[~won]
            slot[todo] = (slot[todo] + 1) & mask

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        n = keys.shape[0]
        if n == 0:
            return np.full(0, -1, dtype=np.int32)
        if self.n_words == 1:
            k = np.ascontiguousarray(keys[:, 0], dtype=np.int64)
            if self.kernel is not None:
                ids = np.empty(n, dtype=np.int32)
                self.kernel.lookup_word(self._table, self._kbuf, k, ids)
                return ids
            return self._lookup_word(k)
        out = np.full(n, -1, dtype=np.int32)
        mask = self._table.shape[0] - 1
        slot = self._slots(keys)
        todo = np.arange(n)
        stored = self.keys
        while todo.size:
            t = self._table[slot[todo]]
            occ = t >= 0
            hit = np.zeros(todo.shape[0], dtype=bool)
            if occ.any():
                hit[occ] = (stored[t[occ]] == keys[todo[occ]]).all(axis=1)
            out[todo[hit]] = t[hit]
            keep = occ & ~hit
            todo = todo[keep]
            slot[todo] = (slot[todo] + 1) & mask
        return out

    def _lookup_word(self, k: np.ndarray) -> np.ndarray:
        table, kbuf = self._table, self._kbuf
        mask = table.shape[0] - 1
        s = self._slots(k)
        ids = table[s]
        miss = np.flatnonzero(kbuf[ids] != k)
        while miss.size:
            t = ids[miss]
            gone = t < 0  # an empty slot ends the probe: absent
            miss = miss[~gone]
            s_m = (s[miss] + 1) & mask
            s[miss] = s_m
            t = table[s_m]
            ids[miss] = t
            miss = miss[kbuf[t] != k[miss]]
        return ids

    def insert(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = keys.shape[0]
        if n == 0:
            return np.full(0, -1, dtype=np.int32), np.zeros(0, dtype=bool)
        if self.size + n > MAX_STATES:
            raise OverflowError("more than 2^31 states")
        self._grow(self.size + n)
        if self.kernel is not None:
            return self._insert_kernel(keys)
        if n <= _SMALL:
            return self._insert_small(keys)
        if self.n_words == 1:
            return self._insert_word(np.ascontiguousarray(keys[:, 0], dtype=np.int64))
        return self._insert_words(keys)

    def word_tables(self, m: int):
        if self.n_words != 1 or self.size + m > MAX_STATES:
            return None
        self._grow(self.size + m)
        self._reserve_word(m)
        return False, _NO_TABLE, self._table, self._kbuf

    def word_commit(self, m: int) -> None:
        self._n1 += m

    def _insert_kernel(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`insert` by the compiled kernels (same ids, same table invariant)."""
        n = keys.shape[0]
        ids = np.empty(n, dtype=np.int32)
        is_new = np.zeros(n, dtype=bool)
        if self.n_words == 1:
            k = np.ascontiguousarray(keys[:, 0], dtype=np.int64)
            pre = n >= _PARALLEL and self.kernel.threads() > 1
            if pre:
                self.kernel.lookup_word_par(self._table, self._kbuf, k, ids)
            if self.kernel.insert_word(self._table, self._kbuf, self._n1, k, ids, is_new, n <= _SMALL, pre):
                self._append_word(k[is_new])
        else:
            keys = np.ascontiguousarray(keys, dtype=np.int64)
            if self.kernel.insert_words(self._table, self._keys.view(), self.size, keys, ids, is_new, n <= _SMALL):
                self._keys.append(keys[is_new])
        return ids, is_new

    def _insert_small(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Scalar path for tiny batches, with :meth:`DenseIndex._insert_small`'s numbering (first occurrences)."""
        ids = self.lookup(keys)
        is_new = np.zeros(keys.shape[0], dtype=bool)
        fresh: dict[tuple, int] = {}
        rows = []
        for i, kt in enumerate(map(tuple, keys.tolist())):
            if ids[i] >= 0:
                continue
            v = fresh.get(kt)
            if v is None:
                v = fresh[kt] = self.size + len(fresh)
                is_new[i] = True
                rows.append(i)
            ids[i] = v
        if rows:
            first = self.size
            if self.n_words == 1:
                self._append_word(np.ascontiguousarray(keys[rows, 0], dtype=np.int64))
            else:
                self._keys.append(keys[rows])
            self._place(np.arange(first, self.size, dtype=np.int32))
        return ids, is_new

    def _insert_word(self, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`insert` of one-word keys (same result as :meth:`_insert_words`)."""
        n = k.shape[0]
        table, kbuf = self._table, self._kbuf
        mask = table.shape[0] - 1
        s = self._slots(k)
        ids = table[s]
        is_new = np.zeros(n, dtype=bool)
        miss = np.flatnonzero(kbuf[ids] != k)  # not at its home slot: absent, or displaced
        if miss.size == 0:
            return ids, is_new
        # 1. read-only probing: a stored key is found, an absent one ends on an empty slot
        absent = []
        while miss.size:
            t = ids[miss]
            gone = t < 0
            if gone.any():
                absent.append(miss[gone])
                miss = miss[~gone]
            s_m = (s[miss] + 1) & mask
            s[miss] = s_m
            t = table[s_m]
            ids[miss] = t
            miss = miss[kbuf[t] != k[miss]]
        if not absent:
            return ids, is_new
        new = absent[0] if len(absent) == 1 else np.sort(np.concatenate(absent))
        # 2. the absent keys race for empty slots: every contender writes its marker, the last writer
        #    wins (so of equal keys the last occurrence in the batch); equal keys move together, so the
        #    others on a won slot are its duplicates or different keys that move on to the next empty slot
        kn = k[new]
        sn = s[new]
        j = np.arange(new.shape[0], dtype=np.int32)
        win_j, win_s, dup_j, dup_of = [], [], [], []
        while j.size:
            table[sn] = -2 - j
            back = -2 - table[sn]
            won = back == j
            same = ~won & (kn[back] == kn[j])
            win_j.append(j[won])
            win_s.append(sn[won])
            if same.any():
                dup_j.append(j[same])
                dup_of.append(back[same])
            lose = ~(won | same)
            j, sn = j[lose], sn[lose]
            if j.size:
                sn = (sn + 1) & mask
                busy = np.flatnonzero(table[sn] != -1)
                while busy.size:
                    sn[busy] = (sn[busy] + 1) & mask
                    busy = busy[table[sn[busy]] != -1]
        if len(win_j) == 1:
            wj, ws = win_j[0], win_s[0]
        else:
            wj, ws = np.concatenate(win_j), np.concatenate(win_s)
            order = np.argsort(wj, kind="stable")
            wj, ws = wj[order], ws[order]
        size = self._n1
        new_ids = np.arange(size, size + wj.shape[0], dtype=np.int32)
        table[ws] = new_ids
        pos = new[wj]
        ids[pos] = new_ids
        is_new[pos] = True
        if dup_j:
            dj, do = np.concatenate(dup_j), np.concatenate(dup_of)
            ids[new[dj]] = ids[new[do]]
        self._append_word(kn[wj])
        return ids, is_new

    def _reserve_word(self, m: int) -> None:
        """Room for ``m`` more one-word keys in ``_kbuf``, its last entry staying the sentinel -1."""
        size = self._n1
        if size + m + 1 > self._kbuf.shape[0]:
            cap = self._kbuf.shape[0]
            while size + m + 1 > cap:
                cap *= 2
            buf = np.empty(cap, dtype=np.int64)
            buf[:size] = self._kbuf[:size]
            buf[-1] = -1
            self._kbuf = buf

    def _append_word(self, kn: np.ndarray) -> None:
        size, m = self._n1, kn.shape[0]
        self._reserve_word(m)
        self._kbuf[size : size + m] = kn
        self._n1 = size + m

    def _insert_words(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = keys.shape[0]
        ids = np.full(n, -1, dtype=np.int32)
        is_new = np.zeros(n, dtype=bool)
        table = self._table
        mask = table.shape[0] - 1
        slot = self._slots(keys)
        stored = self.keys
        dup_of = np.full(n, -1, dtype=np.int64)
        winner = np.zeros(n, dtype=bool)
        todo = np.arange(n)
        while todo.size:
            t = table[slot[todo]]
            resolved = np.zeros(todo.shape[0], dtype=bool)
            # slot holds a stored state
            occ = t >= 0
            if occ.any():
                i = np.flatnonzero(occ)
                eq = (stored[t[i]] == keys[todo[i]]).all(axis=1)
                ids[todo[i[eq]]] = t[i[eq]]
                resolved[i[eq]] = True
            # slot holds a marker of this batch (a winner of an earlier round)
            mk = t <= -2
            if mk.any():
                i = np.flatnonzero(mk)
                other = -2 - t[i].astype(np.int64)
                eq = (keys[other] == keys[todo[i]]).all(axis=1)
                dup_of[todo[i[eq]]] = other[eq]
                resolved[i[eq]] = True
            # empty slot: race for it
            emp = t == -1
            if emp.any():
                i = np.flatnonzero(emp)
                p = todo[i]
                marker = (-2 - p).astype(np.int32)
                table[slot[p]] = marker
                won = table[slot[p]] == marker
                winner[p[won]] = True
                resolved[i[won]] = True
            # losers of a race stay on their slot (they will compare with the winner);
            # mismatches move on
            move = ~resolved & ~emp
            adv = todo[move]
            slot[adv] = (slot[adv] + 1) & mask
            todo = todo[~resolved]
        wpos = np.flatnonzero(winner)
        new_ids = np.arange(self.size, self.size + wpos.shape[0], dtype=np.int32)
        table[slot[wpos]] = new_ids
        ids[wpos] = new_ids
        d = np.flatnonzero(dup_of >= 0)
        ids[d] = ids[dup_of[d]]
        is_new[wpos] = True
        self._keys.append(keys[wpos])
        return ids, is_new


class AdaptiveIndex(_Index):
    """One-word keys over a large dense-able space: a hash index until the dense map costs no more.

    The dense map of ``space`` slots takes ``4 * space`` bytes once the
    reached states are spread over all its pages (a transfer line of 1.3
    million states in a space of 41 million slots: 164 MB, against 32 MB for
    the hash index).  So the states go into a :class:`HashIndex` first, and
    move to a :class:`DenseIndex` (faster) as soon as the hash index holds at
    least the dense map's bytes.  Both number states alike (ids in order of
    the winning position in the batch; tiny batches by first occurrence;
    ``tests/explicit/test_statespace.py``), so the switch changes no id.
    """

    def __init__(self, space: int, capacity: int = 1 << 16):
        self.space = space
        self._impl: HashIndex | DenseIndex = HashIndex(1, capacity=capacity)

    @property
    def kernel(self):
        return self._impl.kernel

    @kernel.setter
    def kernel(self, mod) -> None:
        self._impl.kernel = mod

    @property
    def dense(self) -> bool:
        """Whether the states moved to the dense map."""
        return isinstance(self._impl, DenseIndex)

    @property
    def size(self) -> int:
        return self._impl.size

    @property
    def keys(self) -> np.ndarray:
        return self._impl.keys

    @property
    def nbytes(self) -> int:
        return self._impl.nbytes

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        return self._impl.lookup(keys)

    def insert(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = self._impl.insert(keys)
        self._settle()
        return out

    def word_tables(self, m: int):
        return self._impl.word_tables(m)

    def word_commit(self, m: int) -> None:
        self._impl.word_commit(m)
        self._settle()

    def _settle(self) -> None:
        """Move to the dense map once the hash index holds at least its bytes."""
        if not self.dense and self._impl.nbytes >= 4 * self.space:
            old = self._impl
            new = DenseIndex(self.space)
            stored = old.keys
            new._map[stored[:, 0]] = np.arange(1, stored.shape[0] + 1, dtype=np.int32)
            new._keys.append(stored)
            new.kernel = old.kernel
            self._impl = new


def make_index(layout: Layout, *, dense_limit: int = DENSE_LIMIT, dense_eager: int = DENSE_EAGER):
    """The fastest index that fits ``layout`` without costing more memory than a hash index.

    One word and at most ``dense_eager`` slots: :class:`DenseIndex`; at most
    ``dense_limit``: :class:`AdaptiveIndex`; otherwise :class:`HashIndex`.
    """
    if layout.n_words == 1 and layout.space_exact is not None and layout.space_exact <= dense_limit:
        if layout.space_exact <= dense_eager:
            return DenseIndex(layout.space_exact)
        return AdaptiveIndex(layout.space_exact)
    return HashIndex(layout.n_words)


def parent_path(parent: np.ndarray, parent_event: np.ndarray, state: int) -> list[tuple[int, int]]:
    """The path of a breadth-first search tree from its root to ``state``: ``[(event, state), ...]``.

    ``parent[s]`` is the state ``s`` was first reached from (-1 at a root) and
    ``parent_event[s]`` the event that reached it; BFS order makes the path a
    shortest one.  Shared by every search that keeps parent pointers (the
    product's, the joint system's).
    """
    out = []
    s = int(state)
    while parent[s] >= 0:
        out.append((int(parent_event[s]), s))
        s = int(parent[s])
    out.reverse()
    return out
