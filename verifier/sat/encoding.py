"""Propositional encoding of a synchronous product for the SAT engine.

Idea
----
A product of deterministic automata ``A_1 || ... || A_n`` becomes a symbolic
transition system over Boolean variables, unrolled in time (Biere et al.,
"Symbolic model checking without BDDs", TACAS 1999):

* **state** (required): one-hot variables ``x[c, q, t]`` -- component ``c`` is
  in state ``q`` at time ``t`` -- with an exactly-one constraint per component
  and time (:meth:`Encoding.valid`).  One-hot keeps IC3 cubes meaningful: a
  cube is a set of *atoms* ``(c, q)``, dropping an atom means "any state of
  ``c``", and a blocking clause is a disjunction of negated atoms;
* **event** (required): one-hot variables ``e[j, t]``, exactly one event per
  step, with a :mod:`pysat.card` encoding (sequential counter above
  :data:`PAIRWISE_MAX` literals, pairwise below; engine-notes: 147 against
  1,226 clauses for 50 literals);
* **move** variables ``m[c, t] <-> OR_{j in alphabet(c)} e[j, t]``: the
  component takes part in the step.  The *frame condition* is per component,
  not per (event, component) pair: ``not m[c, t] and x[c, q, t] -> x[c, q, t+1]``;
* **transitions**: for every table cell of every component, either
  ``e[j,t] and x[c,q,t] -> x[c,delta(q,j),t+1]`` or, where undefined,
  ``not (e[j,t] and x[c,q,t])`` (the component blocks the event).

The size of one step is linear in the model: the sum of the transition-table
sizes plus the sums of the state and alphabet sizes (about 1,600 clauses for
the 70-component AUV closed loop).  Every variable comes from one
:class:`pysat.formula.IDPool` keyed by ``(what, time)``.

State *properties* are small formulas over atoms (:func:`f_in`, :func:`f_and`,
:func:`f_or`, :func:`f_not`) turned into clauses by a Tseitin encoding with
full equivalences (:meth:`Encoding.formula`), so one literal stands for the
property and its negation.  :class:`SafetyProblem` bundles an encoding, the
property that must hold in every reachable state and the decoding of a run
into the :class:`~verifier.result.Counterexample` the explicit engine would
produce (same kinds: ``uncontrollable``, ``deadlock``, ``invariant``).

Properties
----------
* *controllable*: for every uncontrollable event ``u`` and specification ``s``
  having ``u``: "some plant having ``u`` disables it, or ``s`` enables it" --
  a CNF whose clauses are disjunctions of atoms;
* *deadlock-free*: "the state is marked or some event is enabled";
* *invariant*: a predicate of :mod:`verifier.model.predicate`;
* *reachable*: the negation of a target predicate (a counterexample to
  ``not target`` is a witness for the target).

Limitations
-----------
One-hot state variables cost ``n`` variables for an ``n``-state component
(a log encoding would need ``ceil(log2 n)``); the models of this toolkit have
small components, so the simpler cubes win.  The encoding is of the product
as given: no cone-of-influence reduction and no symmetry reduction.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from pysat.card import CardEnc, EncType
from pysat.formula import IDPool

from ..errors import ModelError
from ..model.automaton import Automaton, Event
from .formula import Atom, Formula
from .solver import Run

__all__ = ["PAIRWISE_MAX", "Encoding", "atom_holds", "negated_atom"]


def negated_atom(c: int, q: int) -> Atom:
    """The atom "component ``c`` is *not* in state ``q``": ``(c, ~q)`` (a negative second entry).

    Cubes are sets of atoms; a positive atom ``(c, q)`` (``q >= 0``) says the
    component is in state ``q``, a negative one ``(c, ~q)`` that it is not.
    Under the one-hot validity constraints ``(c, q)`` equals the cube of the
    negative atoms of every other state of ``c``, and dropping some of those
    widens the cube to "``c`` in one of these states" (IC3's group widening,
    :meth:`verifier.sat.ic3.IC3.widen`).
    """
    return (c, ~q)


def atom_holds(state: Sequence[int], atom: Atom) -> bool:
    """Does the full state ``state`` satisfy ``atom`` (positive or negative, see :func:`negated_atom`)?"""
    c, q = atom
    return state[c] == q if q >= 0 else state[c] != ~q


#: Exactly-one constraints over at most this many literals use the pairwise
#: encoding (no auxiliary variables); longer ones a sequential counter.
PAIRWISE_MAX = 5


class Encoding:
    """The synchronous product of ``components`` as clauses over time-indexed variables.

    Parameters
    ----------
    components : sequence of Automaton
        The components, in the order of the traces' state tuples.
    pool : IDPool, optional
        Variable pool (a fresh one by default).

    Attributes
    ----------
    components : tuple of Automaton
    events : tuple of Event
        The union of the alphabets, in order of first appearance (the order of
        :class:`~verifier.explicit.product.SyncProduct`).
    participants : tuple of tuple of int
        For every event, the components that have it.
    pool : IDPool
        Keys are ``(what, time)``: ``(("x", c, q), t)``, ``(("e", j), t)``,
        ``(("m", c), t)``, ``(("f", n), t)`` for formula nodes; cardinality
        encodings take fresh variables from the same pool.

    Raises
    ------
    ModelError
        On no components, duplicate names, or an event with two kinds.
    """

    def __init__(self, components: Sequence[Automaton], *, pool: IDPool | None = None):
        components = tuple(components)
        if not components:
            raise ModelError("the SAT encoding needs at least one component")
        names = [a.name for a in components]
        if len(set(names)) != len(names):
            dup = next(n for n in names if names.count(n) > 1)
            raise ModelError(f"component '{dup}' appears twice in one product")
        events: dict[str, Event] = {}
        for a in components:
            for e in a.events:
                old = events.setdefault(e.name, e)
                if old.kind is not e.kind:
                    raise ModelError(
                        f"event '{e.name}' is {old.kind.value} in one component and {e.kind.value} here",
                        automaton=a.name,
                    )
        self.components = components
        self.names = tuple(names)
        self.events: tuple[Event, ...] = tuple(events.values())
        self.event_index = {e.name: j for j, e in enumerate(self.events)}
        self.sizes = tuple(a.n_states for a in components)
        self.pool = pool if pool is not None else IDPool()
        parts: list[list[int]] = [[] for _ in self.events]
        # per component: list of (global event, local column)
        self._alpha: list[list[tuple[int, int]]] = []
        for c, a in enumerate(components):
            row = []
            for jl, e in enumerate(a.events):
                j = self.event_index[e.name]
                parts[j].append(c)
                row.append((j, jl))
            self._alpha.append(row)
        self.participants = tuple(tuple(p) for p in parts)
        # precomputed cells: defined (c, q, j, target) and undefined (c, q, j)
        self._defined: list[tuple[int, int, int, int]] = []
        self._undefined: list[tuple[int, int, int]] = []
        self._blocked: list[int] = []  # events some component never enables
        blocked = set()
        for c, a in enumerate(components):
            d = a.delta
            for j, jl in self._alpha[c]:
                col = d[:, jl]
                if not (col >= 0).any():
                    blocked.add(j)
                    continue
                for q in range(a.n_states):
                    t = int(col[q])
                    if t >= 0:
                        self._defined.append((c, q, j, t))
                    else:
                        self._undefined.append((c, q, j))
        self._blocked = sorted(blocked)
        self._node_ids: dict[Formula, int] = {}
        self._xtab: dict[int, list[list[int]]] = {}
        self._xflat: dict[int, np.ndarray] = {}
        self._offsets = np.concatenate([[0], np.cumsum(self.sizes)]).astype(np.int64)
        self._true = self.pool.id(("true", 0))

    # -- variables --------------------------------------------------------------------

    @property
    def k(self) -> int:
        return len(self.components)

    def _table(self, t: int) -> list[list[int]]:
        tab = self._xtab.get(t)
        if tab is None:
            tab = [[self.pool.id((("x", c, q), t)) for q in range(n)] for c, n in enumerate(self.sizes)]
            self._xtab[t] = tab
            self._xflat[t] = np.array([v for row in tab for v in row], dtype=np.int64)
        return tab

    def x(self, c: int, q: int, t: int) -> int:
        """Variable "component ``c`` is in state ``q`` at time ``t``"."""
        return self._table(t)[c][q]

    def e(self, j: int, t: int) -> int:
        """Variable "event ``j`` is the event of step ``t`` (from time t to t+1)"."""
        return self.pool.id((("e", j), t))

    def m(self, c: int, t: int) -> int:
        """Variable "component ``c`` takes part in step ``t``"."""
        return self.pool.id((("m", c), t))

    @property
    def true_lit(self) -> int:
        """A literal fixed to true by :meth:`constants` (used for constant formulas)."""
        return self._true

    def atoms(self) -> list[Atom]:
        """Every atom ``(c, q)``."""
        return [(c, q) for c, n in enumerate(self.sizes) for q in range(n)]

    def cube_lits(self, cube: Iterable[Atom], t: int) -> list[int]:
        """The literals of the atoms of ``cube`` at time ``t`` (a negative atom, :func:`negated_atom`: negated)."""
        tab = self._table(t)
        return [tab[c][q] if q >= 0 else -tab[c][~q] for c, q in cube]

    def clause_lits(self, cube: Iterable[Atom], t: int) -> list[int]:
        """The clause blocking ``cube`` (negated atoms) at time ``t``."""
        tab = self._table(t)
        return [-tab[c][q] if q >= 0 else tab[c][~q] for c, q in cube]

    # -- clauses ----------------------------------------------------------------------

    def constants(self) -> list[list[int]]:
        return [[self._true]]

    def _exactly_one(self, lits: list[int]) -> list[list[int]]:
        if len(lits) == 1:
            return [[lits[0]]]
        enc = EncType.pairwise if len(lits) <= PAIRWISE_MAX else EncType.seqcounter
        return CardEnc.equals(lits=lits, bound=1, vpool=self.pool, encoding=enc).clauses

    def valid(self, t: int) -> list[list[int]]:
        """Exactly one state per component at time ``t``."""
        out = []
        for c, n in enumerate(self.sizes):
            out.extend(self._exactly_one([self.x(c, q, t) for q in range(n)]))
        return out

    def initial(self, t: int = 0) -> list[list[int]]:
        """Every component in its initial state at time ``t`` (units, the other atoms false)."""
        out = []
        for c, a in enumerate(self.components):
            for q in range(a.n_states):
                out.append([self.x(c, q, t) if q == a.initial else -self.x(c, q, t)])
        return out

    def state_units(self, state: Sequence[int], t: int) -> list[int]:
        """Assumption literals fixing the full state ``state`` at time ``t``."""
        return [self.x(c, int(q), t) for c, q in enumerate(state)]

    def step(self, t: int) -> list[list[int]]:
        """The transition relation from time ``t`` to ``t + 1`` (without :meth:`valid` of t+1).

        Exactly one event; every participant enables it and moves; every other
        component keeps its state.
        """
        x, e, m = self.x, self.e, self.m
        if not self.events:
            return [[]]  # no event: no step at all
        out = self._exactly_one([e(j, t) for j in range(len(self.events))])
        for j in self._blocked:
            out.append([-e(j, t)])
        for c, q, j, tq in self._defined:
            out.append([-e(j, t), -x(c, q, t), x(c, tq, t + 1)])
        for c, q, j in self._undefined:
            out.append([-e(j, t), -x(c, q, t)])
        for c, n in enumerate(self.sizes):
            mc = m(c, t)
            alpha = [e(j, t) for j, _ in self._alpha[c]]
            out.append([-mc] + alpha)
            for lit in alpha:
                out.append([-lit, mc])
            for q in range(n):
                out.append([mc, -x(c, q, t), x(c, q, t + 1)])
        return out

    def guarded_step(self, t: int, guard: int) -> list[list[int]]:
        """:meth:`step` with every clause guarded by ``-guard``: the step holds only under ``guard``.

        Engines that ask questions about a single state in a solver that also
        holds the transition relation (IC3's frame solvers) need this: with an
        unguarded relation a state without successors (a deadlock) would be
        invisible to them.
        """
        return [[-guard] + cl for cl in self.step(t)]

    def formula(self, f: Formula, t: int) -> tuple[int, list[list[int]]]:
        """A literal equivalent to ``f`` at time ``t`` and the Tseitin clauses defining it.

        The same ``(f, t)`` always gives the same literal and clauses, so the
        clauses can be added to several solvers.
        """
        clauses: list[list[int]] = []
        memo: dict[Formula, int] = {}

        def lit(node: Formula) -> int:
            tag = node[0]
            if tag == "atom":
                return self.x(node[1], node[2], t)
            if tag == "const":
                return self._true if node[1] else -self._true
            if tag == "not":
                return -lit(node[1])
            got = memo.get(node)
            if got is not None:
                return got
            nid = self._node_ids.setdefault(node, len(self._node_ids))
            v = self.pool.id((("f", nid), t))
            kids = [lit(n) for n in node[1]]
            if tag == "and":
                for kl in kids:
                    clauses.append([-v, kl])
                clauses.append([v] + [-kl for kl in kids])
            elif tag == "or":
                clauses.append([-v] + kids)
                for kl in kids:
                    clauses.append([v, -kl])
            else:  # pragma: no cover - programming error
                raise ValueError(f"unknown formula node {tag!r}")
            memo[node] = v
            return v

        return lit(f), clauses

    # -- decoding ---------------------------------------------------------------------

    def model_array(self, model: Sequence[int] | None) -> np.ndarray:
        """A solver model as a boolean array indexed by variable."""
        arr = np.zeros(self.pool.top + 2, dtype=bool)
        if model:
            m = np.asarray(model, dtype=np.int64)
            pos = m[(m > 0) & (m < arr.size)]
            arr[pos] = True
        return arr

    def state_at(self, arr: np.ndarray, t: int) -> tuple[int, ...]:
        """Decode every component's state at time ``t``."""
        self._table(t)
        bits = arr[self._xflat[t]]
        pos = np.flatnonzero(bits)
        if pos.size != self.k:
            raise AssertionError(f"decoding: {pos.size} atoms true at time {t} for {self.k} components")
        comp = np.searchsorted(self._offsets, pos, side="right") - 1
        if not np.array_equal(comp, np.arange(self.k)):
            raise AssertionError(f"decoding: a component has no or several states at time {t}")
        return tuple((pos - self._offsets[:-1]).tolist())

    def event_at(self, arr: np.ndarray, t: int) -> int:
        js = [j for j in range(len(self.events)) if arr[self.e(j, t)]]
        if len(js) != 1:
            raise AssertionError(f"decoding: {len(js)} events at step {t}")
        return js[0]

    def run_from(self, arr: np.ndarray, depth: int) -> Run:
        """Decode a run of ``depth`` steps from a model array."""
        return Run(
            tuple(self.state_at(arr, t) for t in range(depth + 1)),
            tuple(self.event_at(arr, t) for t in range(depth)),
        )

    # -- explicit semantics (for decoding and replay of abstract runs) ----------------

    def initial_state(self) -> tuple[int, ...]:
        return tuple(a.initial for a in self.components)

    def successor(self, state: Sequence[int], j: int) -> tuple[int, ...] | None:
        """The product successor of ``state`` under global event ``j`` (None if disabled)."""
        out = list(state)
        name = self.events[j].name
        for c in self.participants[j]:
            tq = self.components[c].step(int(state[c]), name)
            if tq is None:
                return None
            out[c] = tq
        return tuple(out)

    def replay(self, events: Sequence[int]) -> Run:
        """The run from the initial state along ``events`` (raises ValueError if one is disabled)."""
        s = self.initial_state()
        states = [s]
        for j in events:
            s = self.successor(s, j)
            if s is None:
                raise ValueError(f"event {self.events[j].name} disabled during replay")
            states.append(s)
        return Run(tuple(states), tuple(int(j) for j in events))

    def eval(self, f: Formula, state: Sequence[int]) -> bool:
        """Value of formula ``f`` in the full state ``state``."""
        tag = f[0]
        if tag == "atom":
            return int(state[f[1]]) == f[2]
        if tag == "const":
            return bool(f[1])
        if tag == "not":
            return not self.eval(f[1], state)
        if tag == "and":
            return all(self.eval(g, state) for g in f[1])
        return any(self.eval(g, state) for g in f[1])

    def describe(self) -> dict:
        """A description of the encoding for certificates and reports."""
        return {
            "state": "one-hot: atom (component, state) per component state, exactly one per component",
            "events": "one-hot: exactly one event per step (pairwise up to "
            f"{PAIRWISE_MAX} literals, else sequential counter)",
            "transition": "synchronous product; participants enable and move, "
            "non-participants keep their state (per-component frame condition)",
        }

    def step_size(self) -> int:
        """Clauses of one step of the transition relation (without validity)."""
        return len(self.step(0))
