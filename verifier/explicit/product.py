"""Synchronous product of any number of automata, compiled for vectorised search.

Definition
----------
The synchronous product ``A_1 || ... || A_k`` has states ``(q_1, ..., q_k)``,
initial state ``(q0_1, ..., q0_k)`` and alphabet the union of the alphabets.
An event ``e`` is enabled in ``(q_1, ..., q_k)`` iff ``delta_i(q_i, e)`` is
defined for every ``i`` with ``e`` in the alphabet of ``A_i``; it moves those
components and leaves the others.  A product state is marked iff every
component state is marked (likewise for every other proposition).

Implementation
--------------
:class:`SyncProduct` compiles the components once: a global event table (the
union of the alphabets, in order of first appearance), and for every event the
*participants* (components with the event in their alphabet) with the
transition-table column of each.  Successors of a whole frontier are then
computed per event by one gather per participant (participants ordered most
restrictive first, so later gathers run on fewer rows).  Predecessors use the
inverse of each column, a CSR table built on first use.  The layout of
:mod:`verifier.explicit.statespace` turns local-state rows into keys.

:func:`product` materialises the reachable product as an :class:`Automaton`
(state names ``q1.q2...`` built lazily).  Exploration itself lives in
:mod:`verifier.explicit.explore`.

Limitations: components must be deterministic (the readers guarantee it).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..model.automaton import MARKING, Automaton, Event
from ..errors import ModelError
from .statespace import Layout

__all__ = ["SyncProduct", "ProductStateNames", "local_dtype"]


def local_dtype(max_size: int):
    """Smallest unsigned dtype holding local state indices below ``max_size``."""
    if max_size <= 1 << 8:
        return np.uint8
    if max_size <= 1 << 16:
        return np.uint16
    return np.int32


class SyncProduct:
    """The compiled synchronous product of ``components``.

    Attributes
    ----------
    components : tuple of Automaton
    events : tuple of Event
        Union of the alphabets, in order of first appearance (in the user's components when
        the product is over pre-composed groups: see ``origin``).
    participants : list of numpy.ndarray
        For event ``j``, the indices of the components having it.
    columns : list of list of numpy.ndarray
        For event ``j``, each participant's target column (int32, -1 = undefined),
        in the order of ``participants[j]``.
    layout : Layout
    """

    def __init__(self, components: Sequence[Automaton], *, origin: "Origin | None" = None):
        components = tuple(components)
        self.origin = origin
        if not components:
            raise ModelError("the product of no automata is undefined here: select at least one component")
        names = [a.name for a in components]
        if len(set(names)) != len(names):
            dup = next(n for n in names if names.count(n) > 1)
            raise ModelError(f"component '{dup}' appears twice in one product")
        self.components = components
        events: dict[str, Event] = {}
        # the events in order of first appearance in the user's components: a product of pre-composed
        # groups then explores in exactly the order (state ids, parents, counterexamples) of the plain one
        for a in (components if origin is None else tuple(origin.components) + components):
            for e in a.events:
                old = events.get(e.name)
                if old is None:
                    events[e.name] = e
                elif old.kind is not e.kind:
                    raise ModelError(
                        f"event '{e.name}' is {old.kind.value} in one component and {e.kind.value} here",
                        automaton=a.name,
                    )
        self.events: tuple[Event, ...] = tuple(events.values())
        self.event_index = {e.name: j for j, e in enumerate(self.events)}
        self.k = len(components)
        self.sizes = np.array([a.n_states for a in components], dtype=np.int64)
        self.layout = Layout(self.sizes)
        self.dtype = local_dtype(int(self.sizes.max()))
        self.initial_local = np.array([[a.initial for a in components]], dtype=self.dtype)
        parts: list[list[int]] = [[] for _ in self.events]
        cols: list[list[np.ndarray]] = [[] for _ in self.events]
        fraction: list[list[float]] = [[] for _ in self.events]
        for c, a in enumerate(components):
            for jl, e in enumerate(a.events):
                j = self.event_index[e.name]
                col = np.ascontiguousarray(a.delta[:, jl])
                parts[j].append(c)
                cols[j].append(col)
                fraction[j].append(float(np.count_nonzero(col >= 0)) / a.n_states)
        # most restrictive participant first (heuristic: fewer rows for later gathers)
        self.participants = []
        self.columns = []
        for j in range(len(self.events)):
            order = sorted(range(len(parts[j])), key=lambda i: fraction[j][i])
            self.participants.append(np.array([parts[j][i] for i in order], dtype=np.int64))
            self.columns.append([cols[j][i] for i in order])
        self._inverse: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    # -- per-component data -------------------------------------------------------

    def component_index(self, name: str) -> int:
        for i, a in enumerate(self.components):
            if a.name == name:
                return i
        raise KeyError(name)

    def column_of(self, event: int, component: int) -> np.ndarray | None:
        """Target column of ``component`` for global ``event`` (None if not in its alphabet)."""
        where = np.flatnonzero(self.participants[event] == component)
        return self.columns[event][int(where[0])] if where.size else None

    def inverse(self, event: int, pos: int) -> tuple[np.ndarray, np.ndarray]:
        """CSR ``(indptr, sources)`` of participant number ``pos`` of ``event``."""
        key = (event, pos)
        inv = self._inverse.get(key)
        if inv is None:
            col = self.columns[event][pos]
            src = np.flatnonzero(col >= 0)
            dst = col[src]
            order = np.argsort(dst, kind="stable")
            indptr = np.zeros(col.shape[0] + 1, dtype=np.int64)
            np.add.at(indptr, dst.astype(np.int64) + 1, 1)
            np.cumsum(indptr, out=indptr)
            inv = (indptr, src[order].astype(np.int64))
            self._inverse[key] = inv
        return inv

    def marked(self, local: np.ndarray, proposition: str = MARKING) -> np.ndarray:
        """Marked mask of product states given as local rows."""
        out = np.ones(local.shape[0], dtype=bool)
        for c, a in enumerate(self.components):
            m = a.proposition(proposition)
            if not m.all():
                out &= m[local[:, c]]
        return out

    def enabled_events(self, row: np.ndarray) -> list[int]:
        """Global events enabled at one product state (a local row)."""
        out = []
        for j in range(len(self.events)):
            if all(col[row[c]] >= 0 for c, col in zip(self.participants[j], self.columns[j])):
                out.append(j)
        return out

    def disablers(self, row: np.ndarray, event: int) -> list[int]:
        """Components whose alphabet has ``event`` and which do not define it at ``row``."""
        return [int(c) for c, col in zip(self.participants[event], self.columns[event]) if col[row[c]] < 0]

    # -- presentation: states in terms of the components the user gave --------------------------

    @property
    def user_components(self) -> tuple[Automaton, ...]:
        """The components as the user gave them (before any grouping)."""
        return self.components if self.origin is None else self.origin.components

    def user_rows(self, local: np.ndarray) -> np.ndarray:
        """Local rows in terms of :attr:`user_components`."""
        return local if self.origin is None else self.origin.decode(local)

    def state_names(self, row: np.ndarray) -> tuple[str, ...]:
        """Every user component's state name at one product state."""
        comps = self.user_components
        if self.origin is not None:
            row = self.origin.decode(row[None, :])[0]
        return tuple(a.states[int(row[c])] for c, a in enumerate(comps))


class Origin:
    """How the components of a product were formed from the user's components.

    ``groups[g]`` lists the user components composed into component ``g``, and
    ``member_local[g]`` (``n_g x len(groups[g])``) their states in each of its
    states.  Built by :mod:`verifier.explicit.grouping`.
    """

    def __init__(self, components: Sequence[Automaton], groups, member_local):
        self.components = tuple(components)
        self.groups = [np.asarray(g, dtype=np.int64) for g in groups]
        self.member_local = list(member_local)
        self.dtype = local_dtype(max(a.n_states for a in self.components))

    def decode(self, local: np.ndarray) -> np.ndarray:
        out = np.empty((local.shape[0], len(self.components)), dtype=self.dtype)
        for g, (members, table) in enumerate(zip(self.groups, self.member_local)):
            out[:, members] = table[local[:, g]]
        return out


class ProductStateNames(Sequence):
    """Lazy state names ``q1.q2....`` of product states given as local rows."""

    def __init__(self, components: Sequence[Automaton], local: np.ndarray, sep: str = "."):
        self._components = tuple(components)
        self._local = local
        self._sep = sep

    def __len__(self) -> int:
        return self._local.shape[0]

    @property
    def rows(self) -> np.ndarray:
        """The local rows the names are made of (shared, not a copy: do not modify)."""
        return self._local

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        row = self._local[i]
        return self._sep.join(a.states[int(row[c])] for c, a in enumerate(self._components))

    def __iter__(self):
        for i in range(len(self)):
            yield self[i]
