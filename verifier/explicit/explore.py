"""Explicit-state search of a synchronous product: forward BFS and backward search.

Idea
----
Breadth-first search over the product of :class:`~verifier.explicit.product.SyncProduct`,
vectorised per event: a BFS layer is a contiguous range of state ids (ids are
assigned in discovery order), its local-state rows are gathered once, and for
each event the enabled rows, their successor keys and the new states are
computed with a handful of numpy operations (engine-notes: Python loops over
states run at 30k-100k states/s; this runs at about a million).  Every state
keeps its BFS parent and the event from it, so the path to any state is a
shortest path: counterexamples are shortest by construction.

The search is parameterised, not specialised:

* *monitors* ``(event, A, B)`` record the states where every component of
  group A enables the event and some component of group B disables it
  (controllability: A = plants, B = specifications, uncontrollable events;
  language inclusion: A = one side, B = the other, every event);
* a *predicate* on local-state rows records the states that violate an
  invariant;
* *admit* restricts the search to states accepted by a key test (used by
  synthesis to explore a supervisor inside a larger product);
* edges can be recorded, to materialise the product as an automaton.

:func:`backward` computes the states that can reach a target set (optionally
inside an allowed set) over a :class:`ReverseGraph`, the predecessor lists of
the edges recorded by the forward search (8-10 bytes a transition).  A first
version searched backwards with the inverse of each component's transition
column instead, which needs no edge list; it was 3 times slower than the
forward search on the AUV plant and blew up on the AUV closed loop, where ten
flag specifications each have two predecessors for one state under ``in_h2o``
(2^10 candidate predecessors per state, almost all unreachable).

Large searches run each chunk through the compiled kernels of
:mod:`verifier.explicit.kernel` (numba) instead: the enabled events of a row
come from per-component bit sets of disabled events, each successor key is
computed and looked up in one loop, and the results (ids, parents, edges,
counts) are those of the numpy code (with one-word keys, no ``admit`` and one
thread, one call per chunk of :func:`verifier.explicit.kernel.expand_chunk`,
which writes the new states and reverse edges straight into the space's
buffers), which stays the path of small searches,
of platforms without numba and of ``VERIFIER_KERNEL=numpy``.  With the default
``VERIFIER_KERNEL=auto`` the kernels take over at the layer where the search
holds :data:`KERNEL_AFTER` states or has generated :data:`KERNEL_AFTER_TRANSITIONS`
transitions (fewer on alphabets of :data:`MANY_EVENTS` events or more), because
importing numba and loading the compiled code costs about 1 s of CPU and 100 MiB
per process.

Limits (states, memory, time) stop the search cleanly: the returned
:class:`StateSpace` then has ``complete = False`` and ``stop_reason`` set.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..model.automaton import Automaton, ComponentKind
from .product import ProductStateNames, SyncProduct
from ..errors import LimitReached
from ..resources import NO_LIMITS, Limits, Progress
from ..result import Step, Trace
from .statespace import SMALL_BATCH, Growable, kernel_mode, kernels, make_index, parent_path

__all__ = ["Monitor", "StateSpace", "ReverseGraph", "explore", "backward", "KERNEL_AFTER", "REVERSE_KERNEL_AFTER",
           "reverse_kernels"]

CHUNK = 1 << 18
# with VERIFIER_KERNEL=auto, the compiled kernels take over from the layer where the search holds this many
# states: importing numba and loading the kernels costs about 1 s of CPU and 120 MiB in a process, which the
# kernels win back at about 0.65 us a state (docs/benchmarks.md), i.e. only on searches of ~2 million more states
KERNEL_AFTER = 1 << 21
#: ... or from the layer where it has generated this many transitions (the cost of a search is in its
#: transitions as much as in its states; at 2^24 the AUV plant, 22.3 million transitions, turned to the
#: kernels too late to win back their loading: 1.60 -> 1.83 s user) ...
KERNEL_AFTER_TRANSITIONS = 1 << 25
#: ... or, on a product of at least MANY_EVENTS events, this many: the numpy path makes a few passes per
#: event and chunk, so its cost grows with the alphabet (profisafe_i4host_efa, 733 events: 0.5 million
#: states and 35 million transitions, 8 s of numpy passes against 3 s with the kernels, loading included;
#: on the mid-size models of 27-74 events an early switch costs more than it wins, docs/benchmarks.md)
MANY_EVENTS = 256
KERNEL_AFTER_TRANSITIONS_MANY = 1 << 21
PARALLEL_ROWS = 1 << 12  # chunks of at least this many rows are expanded by all of numba's threads


@dataclass(frozen=True)
class Monitor:
    """Record states where every component of ``a`` enables ``event`` and one of ``b`` disables it.

    ``event`` is a global event index of the product; ``a`` and ``b`` are
    component indices (participants of the event; an empty ``a`` means
    "always enabled on that side").
    """

    event: int
    a: tuple[int, ...]
    b: tuple[int, ...]


class StateSpace:
    """The result of a forward search.

    Attributes
    ----------
    product : SyncProduct
    index : DenseIndex or HashIndex
        Keys -> state ids (ids are BFS order; 0 is the initial state).
    n_transitions : int
        Enabled (state, event) pairs of the explored states (admitted targets only).
    complete : bool
        False if a limit or an early stop cut the search short.
    stop_reason : str or None
    layer_starts : list of int
        First state id of every BFS layer (depth d = ids in
        ``[layer_starts[d], layer_starts[d+1])``).
    violations : (states, events, monitors) int arrays
        Monitor hits, in discovery order.
    bad : numpy.ndarray
        States where the predicate held (invariant violations), ascending.
    edges : (src, event, dst) arrays or None
    """

    def __init__(self, product: SyncProduct):
        self.product = product
        self.index = make_index(product.layout)
        self._local = Growable((product.k,), product.dtype)
        self._parent = Growable((), np.int32)
        self._pevent = Growable((), np.int32)
        self.n_transitions = 0
        self.complete = True
        self.stop_reason: str | None = None
        self.layer_starts: list[int] = [0]
        self.violations = (np.empty(0, np.int32), np.empty(0, np.int32), np.empty(0, np.int32))
        self.bad = np.empty(0, np.int32)
        self.edges: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._reverse: np.ndarray | None = None  # record_edges="reverse": dst << 32 | src, no self-loops
        self._reverse_chunks: list | None = None  # (the same, per chunk, until someone asks for one array)
        self.kernel = None  # the compiled kernels (verifier.explicit.kernel) if the search ran them
        self.seconds = 0.0

    # -- data ------------------------------------------------------------------------

    @property
    def reverse_edges(self) -> np.ndarray | None:
        """The edges of ``record_edges="reverse"``: ``dst << 32 | src`` (int64), self-loops left out; else None."""
        if self._reverse_chunks is not None:
            ch, self._reverse_chunks = self._reverse_chunks, None
            self._reverse = (ch[0] if len(ch) == 1 else np.concatenate(ch)) if ch else np.empty(0, np.int64)
        return self._reverse

    @reverse_edges.setter
    def reverse_edges(self, value: np.ndarray | None) -> None:
        self._reverse_chunks = None
        self._reverse = value

    def take_reverse_chunks(self) -> list | None:
        """Hand over the reverse edges as the search recorded them (a list of arrays; the space keeps none)."""
        if self._reverse_chunks is None:
            if self._reverse is None:
                return None
            self._reverse_chunks = [self._reverse]
        ch, self._reverse_chunks, self._reverse = self._reverse_chunks, None, None
        return ch

    @property
    def n_states(self) -> int:
        return self.index.size

    @property
    def local(self) -> np.ndarray:
        """Local-state rows of every state, shape ``(n_states, k)``."""
        return self._local.view()

    @property
    def keys(self) -> np.ndarray:
        return self.index.keys

    @property
    def parent(self) -> np.ndarray:
        return self._parent.view()

    @property
    def parent_event(self) -> np.ndarray:
        return self._pevent.view()

    @property
    def depth(self) -> int:
        """The largest BFS depth of a state (0 for the initial state alone)."""
        return max(len(self.layer_starts) - 2, 0)

    def depth_of(self, state: int) -> int:
        return int(np.searchsorted(np.asarray(self.layer_starts), state, side="right")) - 1

    @property
    def nbytes(self) -> int:
        return self.index.nbytes + self._local.nbytes + self._parent.nbytes + self._pevent.nbytes

    def lookup_rows(self, local: np.ndarray) -> np.ndarray:
        """State ids of local-state rows (-1 where not reached)."""
        return self.index.lookup(self.product.layout.encode(local))

    def path(self, state: int) -> list[tuple[int, int]]:
        """Shortest path to ``state`` as ``[(event, state), ...]`` (the initial state excluded)."""
        return parent_path(self.parent, self.parent_event, state)

    def trace(self, state: int, *, issuers=None) -> "Trace":
        """The shortest trace from the initial state to ``state``, with every component's state."""
        sp = self.product
        local = self.local
        steps = tuple(Step(sp.events[e].name, sp.state_names(local[s])) for e, s in self.path(state))
        return Trace(tuple(a.name for a in sp.user_components), sp.state_names(local[0]), steps)

    def marked(self, proposition: str | None = None) -> np.ndarray:
        from ..model.automaton import MARKING

        return self.product.marked(self.local, proposition or MARKING)

    # -- materialisation ----------------------------------------------------------------

    def to_automaton(
        self,
        *,
        name: str | None = None,
        kind: ComponentKind | None = None,
        keep: np.ndarray | None = None,
    ) -> Automaton:
        """The explored part as an automaton (needs ``record_edges=True``).

        ``keep`` (bool mask over states, the initial state included) restricts it.
        """
        if self.edges is None:
            raise ValueError("the search did not record edges")
        sp = self.product
        src, ev, dst = self.edges
        local = self.local
        if keep is not None:
            sel = keep[src] & keep[dst]
            src, ev, dst = src[sel], ev[sel], dst[sel]
            renum = np.full(self.n_states, -1, dtype=np.int32)
            kept = np.flatnonzero(keep)
            renum[kept] = np.arange(kept.size, dtype=np.int32)
            src, dst = renum[src], renum[dst]
            local = local[kept]
            initial = int(renum[0])
        else:
            initial = 0
        n = local.shape[0]
        delta = np.full((n, len(sp.events)), -1, dtype=np.int32)
        delta[src, ev] = dst
        props = {}
        for a in sp.components:
            for p in a.propositions:
                props.setdefault(p, sp.marked(local, p))
        if kind is None:
            kind = (
                ComponentKind.PLANT
                if all(a.kind is ComponentKind.PLANT for a in sp.components)
                else ComponentKind.SPEC
            )
        return Automaton(
            name or "||".join(a.name for a in sp.components),
            kind,
            sp.events,
            ProductStateNames(sp.components, local),
            initial,
            delta,
            sp.marked(local),
            props,
            validate=False,
        )


_FULL_AND = 3  # participants tested on every frontier row (whole-row masks); the others filter the rows left


def _event_tables(sp: SyncProduct, j: int):
    """Per participant of event ``j``: its enabled mask and the key delta of its move.

    ``dk[q] = (col[q] - q) * stride`` is what the participant's move adds to the
    key word of the component (None when the event never changes its state),
    so a successor key is the source key plus one gather per participant.
    """
    stride = sp.layout.stride
    ens, dks = [], []
    for p, col in zip(sp.participants[j], sp.columns[j]):
        en = col >= 0
        d = np.where(en, col.astype(np.int64) - np.arange(col.shape[0], dtype=np.int64), 0)
        ens.append(en)
        if not d.any():
            dks.append(None)
            continue
        d *= stride[p]
        # int32 where the deltas fit (the sums stay int64): half the memory of a big component's tables,
        # e.g. the 326,592-state monolithic supervisor of the AUV's supervisor-equivalence search
        dks.append(d.astype(np.int32) if -(1 << 31) < d.min() and d.max() < (1 << 31) else d)
    return ens, dks


def _flat_tables(sp: SyncProduct):
    """The event tables of :func:`_event_tables` as flat arrays for the compiled kernels.

    Participant ``q`` of event ``j`` (``ev_ptr[j] <= q < ev_ptr[j+1]``, in the order of
    ``sp.participants[j]``) is component ``pcomp[q]`` (in key word ``pword[q]``); its target
    column and key deltas are ``cols`` and ``dks`` at ``poff[q] + state``.
    """
    stride = sp.layout.stride
    n_events = len(sp.events)
    nwe = max((n_events + 63) // 64, 1)
    coff = np.zeros(sp.k + 1, np.int64)
    np.cumsum(sp.sizes, out=coff[1:])
    dis = np.zeros((int(coff[-1]), nwe), np.uint64)  # dis[coff[c] + q]: events c has and disables in q
    all_ev = np.zeros(nwe, np.uint64)
    for j in range(n_events):
        all_ev[j // 64] |= np.uint64(1) << np.uint64(j % 64)
    ev_ptr = [0]
    pcomp, pword, poff, cols, dks = [], [], [], [], []
    off = 0
    for j in range(n_events):
        bit = np.uint64(1) << np.uint64(j % 64)
        for p, col in zip(sp.participants[j], sp.columns[j]):
            p = int(p)
            d = np.where(col >= 0, col.astype(np.int64) - np.arange(col.shape[0], dtype=np.int64), 0)
            dis[coff[p] + np.flatnonzero(col < 0), j // 64] |= bit
            pcomp.append(p)
            pword.append(int(sp.layout.word[p]))
            poff.append(off)
            cols.append(col.astype(np.int32))
            dks.append(d * stride[p])
            off += col.shape[0]
        ev_ptr.append(len(pcomp))
    cat = lambda xs, dt: np.concatenate(xs).astype(dt) if xs else np.empty(0, dt)  # noqa: E731
    return (coff, dis, all_ev, np.array(ev_ptr, np.int64), np.array(pcomp, np.int64), np.array(pword, np.int64),
            np.array(poff, np.int64), cat(cols, np.int32), cat(dks, np.int64))


def explore(
    product: SyncProduct,
    *,
    monitors: Sequence[Monitor] = (),
    predicate: Callable[[np.ndarray], np.ndarray] | None = None,
    stop_at_violation: bool = False,
    record_edges: bool | str = False,
    expand_violating: bool = True,
    admit: Callable[[np.ndarray], np.ndarray] | None = None,
    limits: Limits = NO_LIMITS,
    max_states: int | None = None,
    progress: Callable[[Progress], None] | None = None,
    phase: str = "explore",
    chunk: int = CHUNK,
) -> StateSpace:
    """Breadth-first search of the reachable states of ``product``.

    Parameters
    ----------
    product : SyncProduct
    monitors : sequence of Monitor
        Enabledness conditions to record (see :class:`Monitor`).
    predicate : callable, optional
        ``predicate(local_rows) -> bool mask`` of *bad* states (invariant
        violations); evaluated on every new state.
    stop_at_violation : bool
        Stop as soon as a BFS layer yields a monitor hit or a bad state (the
        hit is still a shortest one).  Otherwise the search runs to the end and
        the state counts are complete.
    record_edges : bool, "pairs" or "reverse"
        Keep ``(src, event, dst)`` of every transition in ``edges``
        (``"pairs"``: only ``(src, dst)``, the event array is then None;
        ``"reverse"``: only what coreachability needs, in
        ``reverse_edges``: ``dst << 32 | src`` as int64 (8 bytes a
        transition, self-loops left out), which :class:`ReverseGraph` sorts
        in place, or after a compiled search places chunk by chunk).
    expand_violating : bool
        If False, states with a monitor hit are recorded but not expanded
        (synthesis removes them anyway, and what is reachable only through
        them cannot survive); the counts then cover the expanded part only.
    admit : callable, optional
        ``admit(keys) -> bool mask``; successors outside it are not explored
        (nor counted as transitions).  The initial state must be admitted.
    limits : Limits
    max_states : int, optional
        Shorthand for ``Limits(max_states=...)``.
    progress : callable, optional
        Called with a :class:`~verifier.resources.Progress` after every layer.

    Returns
    -------
    StateSpace
    """
    if max_states is not None:
        limits = Limits(max_states=max_states, memory_bytes=limits.memory_bytes, deadline=limits.deadline)
    t0 = time.monotonic()
    sp = product
    space = StateSpace(sp)
    index = space.index
    layout = sp.layout
    word = layout.word
    mon_by_event: dict[int, list[tuple[int, Monitor]]] = {}
    for i, m in enumerate(monitors):
        mon_by_event.setdefault(m.event, []).append((i, m))
    v_states, v_events, v_mons, bad_chunks = [], [], [], []
    e_src, e_ev, e_dst = [], [], []

    init = sp.initial_local
    ikeys = layout.encode(init)
    if admit is not None and not admit(ikeys)[0]:
        raise ValueError("the initial state is not admitted")
    index.insert(ikeys)
    space._local.append(init)
    space._parent.append(np.array([-1], np.int32))
    space._pevent.append(np.array([-1], np.int32))
    if predicate is not None and predicate(init)[0]:
        bad_chunks.append(np.array([0], np.int32))

    n_events = len(sp.events)
    ev_dtype = np.int16 if n_events < (1 << 15) else np.int32
    participants = [[int(p) for p in ps] for ps in sp.participants]
    columns = sp.columns
    tables = [_event_tables(sp, j) for j in range(n_events)]
    one_word = layout.n_words == 1
    mode = kernel_mode()
    switch_trans = KERNEL_AFTER_TRANSITIONS_MANY if n_events >= MANY_EVENTS else KERNEL_AFTER_TRANSITIONS
    kern = None  # the compiled kernels, once they run (VERIFIER_KERNEL; auto: from KERNEL_AFTER states on, or
    # KERNEL_AFTER_TRANSITIONS transitions)
    fused = None  # the scratch of the one-pass kernel, where it applies (one key word, no admit, one thread)
    n_trans = 0
    start, end = 0, 1
    found = bool(bad_chunks)
    stop = None
    while start < end and not (stop_at_violation and found):
        if kern is None and mode != "numpy" and (mode == "numba" or index.size >= KERNEL_AFTER
                                                  or n_trans >= switch_trans):
            kern = kernels()
            if kern is not None:
                flat = _flat_tables(sp)
                index.kernel = kern
                if one_word and admit is None and record_edges in (False, "reverse") and kern.threads() == 1:
                    fused = _Work(flat[2].shape[0])
            else:
                mode = "numpy"
        for a in range(start, end, chunk):
            b = min(a + chunk, end)
            L = space.local[a:b]
            K = index.keys[a:b, 0] if one_word else index.keys[a:b]
            fid = np.arange(a, b, dtype=np.int32)
            if kern is not None:
                base_k = None
                if mon_by_event:
                    viol = _monitor_hits(sp, mon_by_event, L.T.astype(np.intp), fid, v_states, v_events, v_mons)
                    if viol is not None:
                        found = True
                        if not expand_violating:
                            base_k = np.flatnonzero(~viol)
                if base_k is None:
                    base_k = np.arange(b - a)
                if fused is not None:
                    n_trans, found = _chunk_fused(kern, flat, fused, space, index, L, K, base_k, a, predicate,
                                                  record_edges == "reverse", n_trans, found, e_src, bad_chunks)
                else:
                    n_trans, found = _chunk_kernel(kern, flat, space, index, L, K, base_k, a, one_word, admit, predicate,
                                               record_edges, ev_dtype, n_trans, found, e_src, e_ev, e_dst, bad_chunks)
                stop = limits.exceeded(index.size)
                if stop:
                    break
                continue
            # one contiguous row per component (fast column gathers), as intp: numpy converts any other
            # index dtype to intp on every fancy-indexing call
            LT = L.T.astype(np.intp)
            base = None  # frontier rows to expand (None: all of them)
            segs: list = []  # (event, rows) of this chunk
            seg_keys: list = []  # the successor keys of each
            if mon_by_event:
                viol = _monitor_hits(sp, mon_by_event, LT, fid, v_states, v_events, v_mons)
                if viol is not None:
                    found = True
                    if not expand_violating:
                        base = np.flatnonzero(~viol)
            if base is None:
                LTb, Kb = LT, K
            else:  # only the rows without a monitor hit are expanded
                LTb, Kb = LT[:, base], K[base]
            for j in range(n_events):
                ens, dks = tables[j]
                parts = participants[j]
                p0 = parts[0]
                ok = ens[0][LTb[p0]]
                for i in range(1, min(len(parts), _FULL_AND)):  # a few participants: whole-row masks
                    ok &= ens[i][LTb[parts[i]]]
                rows = np.flatnonzero(ok)
                if rows.size and len(parts) > _FULL_AND:  # the rest filter the rows left
                    for i in range(_FULL_AND, len(parts)):
                        rows = rows[ens[i][LTb[parts[i]][rows]]]
                        if rows.size == 0:
                            break
                if rows.size == 0:
                    continue
                sk = Kb[rows]  # fancy indexing: a fresh copy
                if one_word:
                    for p, dk in zip(parts, dks):
                        if dk is not None:
                            sk += dk[LTb[p][rows]]
                else:
                    for p, dk in zip(parts, dks):
                        if dk is not None:
                            sk[:, word[p]] += dk[LTb[p][rows]]
                if base is not None:
                    rows = base[rows]
                if admit is not None:
                    ok = admit(sk[:, None] if one_word else sk)
                    if not ok.all():
                        rows, sk = rows[ok], sk[ok]
                        if rows.size == 0:
                            continue
                segs.append((j, rows))
                seg_keys.append(sk)
            if segs:
                # one batched insert per chunk (per-event inserts cost ~0.5 ms of numpy overhead each)
                allk = seg_keys[0] if len(seg_keys) == 1 else np.concatenate(seg_keys)
                ids, new = index.insert(allk[:, None] if one_word else allk)
                n_trans += allk.shape[0]
                if record_edges == "reverse":
                    src = segs[0][1] + a if len(segs) == 1 else np.concatenate([r for _, r in segs])
                    if len(segs) > 1:
                        src += a
                    packed = ids.astype(np.int64)
                    loop = packed == src
                    packed <<= 32
                    packed |= src
                    e_src.append(packed[~loop] if loop.any() else packed)
                elif record_edges:
                    src = segs[0][1] if len(segs) == 1 else np.concatenate([r for _, r in segs])
                    src = src.astype(np.int32)
                    src += a
                    e_src.append(src)
                    if record_edges != "pairs":
                        e_ev.append(np.concatenate([np.full(r.size, j, ev_dtype) for j, r in segs]))
                    e_dst.append(ids)
                if new.any():
                    first = index.size - int(np.count_nonzero(new))
                    parts_new, par_new, ev_new = [], [], []
                    off = 0
                    for j, rows in segs:
                        nw = new[off : off + rows.size]
                        off += rows.size
                        if not nw.any():
                            continue
                        nr = rows[nw]
                        Ln = L[nr]  # fancy indexing: a fresh copy
                        for p, col in zip(participants[j], columns[j]):
                            Ln[:, p] = col[Ln[:, p]]
                        parts_new.append(Ln)
                        par_new.append(nr.astype(np.int32) + a)
                        ev_new.append(np.full(nr.size, j, np.int32))
                    Ln = parts_new[0] if len(parts_new) == 1 else np.concatenate(parts_new)
                    space._local.append(Ln)
                    space._parent.append(par_new[0] if len(par_new) == 1 else np.concatenate(par_new))
                    space._pevent.append(ev_new[0] if len(ev_new) == 1 else np.concatenate(ev_new))
                    if predicate is not None:
                        bad = np.flatnonzero(predicate(Ln))
                        if bad.size:
                            bad_chunks.append((first + bad).astype(np.int32))
                            found = True
            stop = limits.exceeded(index.size)
            if stop:
                break
        space.layer_starts.append(end)
        if progress is not None:
            progress(Progress(phase, index.size, n_trans, len(space.layer_starts) - 1, index.size - end, time.monotonic() - t0))
        if stop:
            break
        start, end = end, index.size
    if stop:
        space.complete = False
        space.stop_reason = stop
    elif start < end:
        space.complete = False
        space.stop_reason = "stopped at the first violation"
    if space.layer_starts[-1] != index.size and space.complete:
        space.layer_starts.append(index.size)
    space.n_transitions = n_trans
    if v_states:
        space.violations = (np.concatenate(v_states), np.concatenate(v_events), np.concatenate(v_mons))
    if bad_chunks:
        space.bad = np.sort(np.concatenate(bad_chunks))
    if record_edges == "reverse":
        space._reverse_chunks = list(e_src)  # (concatenated when asked for: ReverseGraph may not need to)
        e_src.clear()
    elif record_edges:
        cat = lambda xs, dt: np.concatenate(xs) if xs else np.empty(0, dt)  # noqa: E731
        ev = None if record_edges == "pairs" else cat(e_ev, ev_dtype)
        space.edges = (cat(e_src, np.int32), ev, cat(e_dst, np.int32))
    space.kernel = kern
    space.seconds = time.monotonic() - t0
    return space


def _monitor_hits(sp, mon_by_event, LT, fid, v_states, v_events, v_mons):
    """Record the monitor hits of a chunk (rows ``LT``, ids ``fid``); the mask of rows with a hit, or None."""
    n = LT.shape[1]
    viol = None
    for j, mons in mon_by_event.items():
        en = {int(p): col[LT[p]] >= 0 for p, col in zip(sp.participants[j], sp.columns[j])}
        for mi, m in mons:
            ea = np.ones(n, dtype=bool)
            for c in m.a:
                ea &= en[c]
            eb = np.ones(n, dtype=bool)
            for c in m.b:
                eb &= en[c]
            hit = ea & ~eb
            if hit.any():
                viol = hit if viol is None else viol | hit
                hit = np.flatnonzero(hit)
                v_states.append(fid[hit])
                v_events.append(np.full(hit.size, j, np.int32))
                v_mons.append(np.full(hit.size, mi, np.int32))
    return viol


def _chunk_kernel(kern, flat, space, index, L, K, base, a, one_word, admit, predicate, record_edges, ev_dtype,
                  n_trans, found, e_src, e_ev, e_dst, bad_chunks):
    """One chunk of :func:`explore` by the compiled kernels: the numpy path's results, step for step."""
    coff, dis, all_ev, ev_ptr, pcomp, pword, poff, cols, dks = flat
    n_events = ev_ptr.shape[0] - 1
    counts = np.zeros(n_events, np.int64)
    base = np.ascontiguousarray(base, dtype=np.int64)
    K = np.ascontiguousarray(K, dtype=np.int64)
    nt = kern.threads()
    if one_word and nt > 1 and base.shape[0] >= PARALLEL_ROWS:
        rows, sk = kern.successors_word_par(L, K, base, coff, dis, all_ev, ev_ptr, pcomp, poff, dks, counts, nt)
    elif one_word:
        rows, sk = kern.successors_word(L, K, base, coff, dis, all_ev, ev_ptr, pcomp, poff, dks, counts)
    else:
        rows, sk = kern.successors_words(L, K, base, coff, dis, all_ev, ev_ptr, pcomp, pword, poff, dks, counts)
    if admit is not None and rows.size:
        ok = admit(sk[:, None] if one_word else sk)
        if not ok.all():
            ev = np.repeat(np.arange(n_events), counts)
            counts = np.bincount(ev[ok], minlength=n_events).astype(np.int64)
            rows, sk = rows[ok], sk[ok]
    if rows.size == 0:
        return n_trans, found
    ids, new = index.insert(sk[:, None] if one_word else sk)
    n_trans += sk.shape[0]
    if record_edges == "reverse":
        e_src.append(kern.pack_reverse(ids, rows, a))
    elif record_edges:
        src = rows + np.int32(a)
        e_src.append(src)
        if record_edges != "pairs":
            e_ev.append(np.repeat(np.arange(n_events, dtype=ev_dtype), counts))
        e_dst.append(ids)
    n_new = int(np.count_nonzero(new))
    if n_new:
        first = index.size - n_new
        Ln, par, pev = kern.new_states(L, rows, counts, new, n_new, ev_ptr, pcomp, poff, cols, a)
        space._local.append(Ln)
        space._parent.append(par)
        space._pevent.append(pev)
        if predicate is not None:
            bad = np.flatnonzero(predicate(Ln))
            if bad.size:
                bad_chunks.append((first + bad).astype(np.int32))
                found = True
    return n_trans, found


class _Work:
    """Scratch arrays of the one-pass kernel, reused from chunk to chunk (grown when a chunk needs more)."""

    def __init__(self, n_event_words: int):
        self.en = np.empty((0, n_event_words), np.uint64)
        self.cap = 0
        self.m_arrays: tuple = ()

    def enabled(self, rows: int) -> np.ndarray:
        """Room for the enabled-event bit sets of ``rows`` rows."""
        if self.en.shape[0] < rows:
            self.en = np.empty((rows, self.en.shape[1]), np.uint64)
        return self.en

    def scratch(self, m: int) -> tuple:
        """``kb, rb, ids, win, pslot, last`` of :func:`~verifier.explicit.kernel.expand_chunk` for ``m`` successors."""
        if self.cap < m:
            self.cap = max(m, 2 * self.cap)
            n = self.cap
            self.m_arrays = (np.empty(n, np.int64), np.empty(n, np.int32), np.empty(n, np.int32), np.zeros(n, np.int32),
                             np.empty(n, np.int64), np.empty(n, np.int64))
        return self.m_arrays


_NO_EDGES = np.empty(0, np.int64)


def _chunk_fused(kern, flat, work, space, index, L, K, base, a, predicate, record, n_trans, found, e_src,
                 bad_chunks):
    """One chunk of :func:`explore` by the one-pass kernel (:func:`verifier.explicit.kernel.expand_chunk`).

    The successors are looked up (or inserted) as they are computed, and the new states and edges written
    straight into the state space's buffers: no key, id or row arrays per successor.  Same result as
    :func:`_chunk_kernel` (and the numpy path), except that the reverse edges of a chunk come in another
    order (a set: :class:`ReverseGraph` sorts them).
    """
    coff, dis, all_ev, ev_ptr, pcomp, pword, poff, cols, dks = flat
    n_events = ev_ptr.shape[0] - 1
    counts = np.zeros(n_events, np.int64)
    base = np.ascontiguousarray(base, dtype=np.int64)
    K = np.ascontiguousarray(K, dtype=np.int64)
    en = work.enabled(base.shape[0])
    m = kern.enabled_counts(L, base, coff, dis, all_ev, en, counts)
    if m == 0:
        return n_trans, found
    tables = index.word_tables(m)
    if tables is None:  # (the id limit is near: the step by step path raises it exactly)
        return _chunk_kernel(kern, flat, space, index, L, K, base, a, True, None, predicate,
                             "reverse" if record else False, np.int32, n_trans, found, e_src, [], [], bad_chunks)
    dense, dmap, table, kbuf = tables
    size = index.size
    lbuf = space._local.reserve(m)
    pbuf = space._parent.reserve(m)
    ebuf = space._pevent.reserve(m)
    edges = np.empty(m, np.int64) if record else _NO_EDGES  # (the pages past the chunk's edges are never touched)
    n_new, ne = kern.expand_chunk(L, K, base, a, en, counts, ev_ptr, pcomp, poff, cols, dks, m <= SMALL_BATCH, dense,
                                  dmap, table, kbuf, size, lbuf, pbuf, ebuf, record, edges, 0, *work.scratch(m))
    index.word_commit(n_new)
    space._local.commit(n_new)
    space._parent.commit(n_new)
    space._pevent.commit(n_new)
    if record:
        e_src.append(edges[:ne])
    n_trans += m
    if n_new and predicate is not None:
        bad = np.flatnonzero(predicate(lbuf[size : size + n_new]))
        if bad.size:
            bad_chunks.append((size + bad).astype(np.int32))
            found = True
    return n_trans, found


def expand_csr(indptr, items, values):
    """For each value v, the range ``items[indptr[v]:indptr[v+1]]`` (concatenated)."""
    st = indptr[values]
    cnt = indptr[values + 1] - st
    csum = np.cumsum(cnt)
    total = int(csum[-1]) if csum.size else 0
    if total == 0:
        return np.empty(0, items.dtype)
    idx = np.repeat(st - (csum - cnt), cnt)
    idx += np.arange(total, dtype=idx.dtype)
    return items[idx]


def _first_occurrences(values: np.ndarray, scratch: np.ndarray) -> np.ndarray:
    """Distinct ``values`` in linear time (``scratch``: an int array covering them)."""
    pos = np.arange(values.size, dtype=scratch.dtype)
    scratch[values] = pos
    return values[scratch[values] == pos]


#: with VERIFIER_KERNEL=auto and numba not yet imported by the process, the predecessor lists and the backward
#: search run compiled from this many edges on: below it importing numba (1.0-1.5 s of CPU) costs more than the
#: compiled counting sort and backward layers save (about 60 ns an edge on agv); once numba is imported (the
#: forward search used its kernels), from any size
REVERSE_KERNEL_AFTER = 1 << 25


def reverse_kernels(n_edges: int):
    """The compiled backward kernels (:mod:`verifier.explicit.reverse_kernel`) for a graph of ``n_edges``, or None.

    ``VERIFIER_KERNEL=numpy``: None; ``numba``: the kernels (a :class:`~verifier.errors.SettingError` when numba
    cannot be imported, as :func:`~verifier.explicit.statespace.kernels`); ``auto``: the kernels when numba is
    already imported or the graph has :data:`REVERSE_KERNEL_AFTER` edges or more, and numba imports.
    """
    mode = kernel_mode()
    if mode == "numpy":
        return None
    if mode == "auto" and n_edges < REVERSE_KERNEL_AFTER and "numba" not in sys.modules:
        return None
    if kernels() is None:  # (numba is missing: auto falls back to numpy, numba raises)
        return None
    from . import reverse_kernel

    return reverse_kernel


class ReverseGraph:
    """Predecessor lists (CSR) of the recorded edges of a :class:`StateSpace`.

    Built by one sort of the edges packed as ``dst << 32 | src`` (int64):
    numpy sorts 64-bit integers with SIMD sorting networks where the CPU has
    them, about 20 ns an edge here (10M edges in 0.2 s); a stable ``argsort``
    of the 32-bit targets takes ten times as long, and SciPy's linear COO ->
    CSR conversion (used before) costs somewhat less than the sort but 0.3 s
    of importing SciPy.  A search with ``record_edges="reverse"`` records the
    packed edges directly, and they are sorted in place (``consume=True``
    hands the array over: the space keeps no edges afterwards), so building
    the lists needs 4 bytes an edge beyond them.  Each list is sorted and may
    repeat a predecessor reached by two events.  Where :func:`reverse_kernels`
    gives the compiled kernels (numba), the same lists come from a counting
    sort in linear time and :func:`backward` runs its layers compiled.  After a
    search by the compiled forward kernels, ``consume=True`` places the
    recorded chunks by a counting sort instead
    (:func:`verifier.explicit.reverse_kernel.place_sources`, no concatenation), and each
    list is in recording order: the same sets, so the same backward search.
    ``events`` restricts the
    graph to the edges labelled with those global event indices.
    """

    def __init__(self, space: "StateSpace", events: Sequence[int] | None = None, *, consume: bool = False):
        n = space.n_states
        self.n_states = n
        packed = None
        if (consume and events is None and getattr(space, "kernel", None) is not None
                and getattr(space, "_reverse_chunks", None) is not None):
            # after a compiled forward search: the counting sort places the recorded chunks one by one, each
            # released once placed (no concatenation, no sort: 12 bytes an edge at the peak instead of 16); the
            # lists then keep the recording order, not sorted
            chunks = space.take_reverse_chunks()
            m = sum(int(c.shape[0]) for c in chunks)
            self.kernel = reverse_kernels(m)
            if self.kernel is not None:
                self.indptr = np.zeros(n + 1, np.int64)
                for c in chunks:
                    self.kernel.count_targets(c, self.indptr)
                self.kernel.open_rows(self.indptr)
                self.preds = np.empty(m, np.int32)
                while chunks:
                    self.kernel.place_sources(chunks.pop(0), self.indptr, self.preds)
                return
            packed = np.concatenate(chunks) if chunks else np.zeros(0, np.int64)
        if packed is None and space.reverse_edges is not None and events is None:
            packed = space.reverse_edges
            if consume:
                space.reverse_edges = None
            else:
                packed = packed.copy()
        elif packed is None:
            if space.edges is None:
                raise ValueError("the search did not record edges")
            src, ev, dst = space.edges
            if events is not None:
                if ev is None:
                    raise ValueError("the search recorded edges without their events")
                sel = np.zeros(len(space.product.events), dtype=bool)
                sel[list(events)] = True
                keep = sel[ev]
                src, dst = src[keep], dst[keep]
            packed = dst.astype(np.int64)
            packed <<= 32
            packed |= src.astype(np.int64)
        self.n_states = n
        self.kernel = reverse_kernels(packed.size)
        if self.kernel is not None:  # a counting sort: the same lists in linear time
            self.indptr, self.preds = self.kernel.csr_from_packed(packed, n)
            del packed
            return
        packed.sort()
        # row v is packed[indptr[v]:indptr[v+1]]: the packed values in [v << 32, (v + 1) << 32)
        self.indptr = np.searchsorted(packed, np.arange(n + 1, dtype=np.int64) << 32)
        packed &= 0xFFFFFFFF
        self.preds = packed.astype(np.int32)
        del packed

    def predecessors(self, states: np.ndarray) -> np.ndarray:
        return expand_csr(self.indptr, self.preds, states)


def backward(
    graph: ReverseGraph,
    targets: np.ndarray,
    *,
    allowed: np.ndarray | None = None,
    progress: Callable[[Progress], None] | None = None,
    phase: str = "backward",
    limits: Limits | None = None,
) -> np.ndarray:
    """States from which a ``targets`` state is reachable in ``graph``.

    Parameters
    ----------
    graph : ReverseGraph
        Predecessor lists of a forward search (possibly of some events only).
    targets : bool mask over the states
    allowed : bool mask, optional
        Only paths through allowed states count (targets outside it are ignored).
    limits : Limits, optional
        Time and memory limits, looked at after every layer (the state count is
        the forward search's, already within its limit).

    Returns
    -------
    numpy.ndarray of bool
        ``reach[s]`` iff some path of allowed states leads from ``s`` to a target.

    Raises
    ------
    LimitReached
        ``limits`` stopped the pass (the caller's answer is ``unknown``).
    """
    t0 = time.monotonic()
    seen = np.array(targets, dtype=bool, copy=True)
    if allowed is not None:
        seen &= allowed
    frontier = np.flatnonzero(seen)
    scratch = np.empty(seen.size, dtype=np.int32)
    kern = getattr(graph, "kernel", None)
    if kern is not None:
        frontier = frontier.astype(np.int32)  # (one compiled specialisation: frontiers are int32)
    depth = 0
    count = frontier.size
    while frontier.size:
        if kern is not None:  # the same layers, compiled (the next frontier is written into scratch)
            k = kern.backward_layer(graph.indptr, graph.preds, frontier, seen,
                                    seen if allowed is None else allowed, allowed is not None, scratch)
            if k == 0:
                break
            frontier = scratch[:k].copy()
        else:
            pre = graph.predecessors(frontier)
            keep = ~seen[pre]
            if allowed is not None:
                keep &= allowed[pre]
            pre = pre[keep]
            if pre.size == 0:
                break
            frontier = _first_occurrences(pre, scratch)
            seen[frontier] = True
        count += frontier.size
        depth += 1
        if progress is not None:
            progress(Progress(phase, count, 0, depth, frontier.size, time.monotonic() - t0))
        if limits is not None:
            why = limits.exceeded(0)  # time and memory only
            if why is not None:
                raise LimitReached(f"{why} ({phase}, after {depth:,} backward layers)", states=seen.size)
    return seen
