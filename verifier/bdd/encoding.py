"""Symbolic encoding of a synchronous product: variables, orderings, relations, counts.

Idea
----
Each component ``c`` with ``n_c`` states gets ``b_c = ceil(log2 n_c)`` Boolean
variables (a binary, or *log*, encoding of its local state index, most
significant bit first; a one-state component gets none), in two copies:
current ``x{c}_{k}`` and next ``y{c}_{k}``, interleaved (``x``, ``y``, ``x``,
``y``, ...) so that renaming one copy into the other keeps the relative order
and the identity relation of a bit is a BDD of three nodes.  Codes
``>= n_c`` are invalid; they never appear in a set computed from the initial
state, and :attr:`Encoding.valid` excludes them where a fixpoint starts from a
complement.

The transition relation is *partitioned by event* (Burch, Clarke and Long
1991): ``R_e`` is the conjunction, over the components ``c`` that have ``e``
in their alphabet (the *participants*), of the local relations
``T_{c,e}(x_c, y_c)``.  The variables of the other components do not occur
in ``R_e`` at all, and the image neither quantifies nor renames them: the
frame condition "non-participants keep their state" is implicit, so the size
of ``R_e`` is that of the participants' relations only.  Image and preimage
are one relational product each (CUDD's ``Cudd_bddAndAbstract`` through
``dd.cudd.and_exists``), which quantifies each variable as soon as the
recursion has passed its level (early quantification inside the product);
the rename of the participants' variables between the two copies is a second
relational product with their identity ``I_P = AND_k (x_k <-> y_k)``::

    Img_e(S) = exists y_P. I_P and (exists x_P. S and R_e)      (= (exists x_P. S and R_e)[y_P := x_P])
    Pre_e(S) = exists y_P. R_e and (exists x_P. I_P and S)      (= exists y_P. R_e and S[x_P := y_P])

Variable ordering
-----------------
The ordering is by component (the bits of one component stay together) and is
computed from the interaction graph (:func:`verifier.model.interaction.interaction_graph`):

``model``   the order of the model file;
``rcm``     reverse Cuthill-McKee on the interaction graph (bandwidth reduction);
``greedy``  start with the component of largest weighted degree, then repeatedly
            place the component sharing most events with those already placed;
``force``   FORCE (Aloul, Markov and Sakallah 2003): events are hyperedges;
            every component moves to the mean centre of gravity of its events,
            iterated from the greedy order; the order of least total event
            span (sum over events of the distance, in variables, between the
            first and last participant) is kept.  The default.

Measured on Waters models (peak live nodes and seconds of the nonblocking
check, ``bench/bdd_orderings.py``, 2 cores; the table is in ``docs/bdd.md``):
no heuristic wins everywhere, ``force`` is within 4x of the best on every
model measured (1.0-1.6x but on the transfer lines, where ``rcm`` is best),
while ``model`` loses 17-33x on the AGVs and ``rcm`` 76x on big_bmw
(bandwidth counts an event shared by many components as many edges, FORCE as
one hyperedge).

Counting
--------
CUDD's minterm count is a double, inexact beyond 2**53 states; the counts here
are exact (Python integers) by one traversal of the BDD with a memo shared by
all the sets counted together (:meth:`Encoding.count_many`), so counting the
transitions of every event costs little more than counting the states.

Limitations
-----------
Dynamic reordering (sifting) is off by default: it makes runs irreproducible
and, on the models measured, did not pay for itself; ``reordering=True``
turns it on.  A component of many states (a supervisor of 10^5 states) is
encoded from its state list, one cube per state: its relation is built in
time linear in its transitions, and may be large.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import dd.cudd as _cudd
import numpy as np

from ..model.automaton import Automaton
from ..model.interaction import event_participants, interaction_graph
from ..model.predicate import Bound

__all__ = ["ORDERINGS", "variable_order", "event_span", "EventRelation", "Encoding"]

ORDERINGS = ("force", "greedy", "rcm", "model")

#: Cells of the boolean event-precedence matrix of :func:`causal_order` up to which it is
#: dense (64 MiB); above, a set of event indices per event.
DENSE_PRECEDENCE = 1 << 26


# -- orderings ------------------------------------------------------------------------


def _bits(a: Automaton) -> int:
    return max(0, (a.n_states - 1).bit_length())


def event_span(components: Sequence[Automaton], order: Sequence[int]) -> int:
    """Sum over events of the distance in variables between its first and last participant under ``order``."""
    start, pos = {}, 0
    for c in order:
        start[c] = pos
        pos += 2 * _bits(components[c])
    total = 0
    for parts in event_participants(components).values():
        if len(parts) > 1:
            lo = min(start[c] for c in parts)
            hi = max(start[c] + 2 * _bits(components[c]) for c in parts)
            total += hi - lo
    return total


def _greedy(components) -> list[int]:
    g = interaction_graph(components)
    names = [a.name for a in components]
    w = {i: {} for i in range(len(components))}
    for u, v, d in g.edges(data="weight"):
        i, j = g.nodes[u]["index"], g.nodes[v]["index"]
        w[i][j] = w[j][i] = d
    degree = {i: sum(w[i].values()) for i in w}
    placed: list[int] = []
    score = {i: 0 for i in w}  # weight to the placed components
    left = set(w)
    while left:
        if placed and any(score[i] for i in left):
            last = placed[-1]
            nxt = max(left, key=lambda i: (score[i], w[i].get(last, 0), degree[i], -i))
        else:
            nxt = max(left, key=lambda i: (degree[i], -i))
        placed.append(nxt)
        left.discard(nxt)
        for j, x in w[nxt].items():
            score[j] += x
    assert len(placed) == len(names)
    return placed


def _rcm(components) -> list[int]:
    import networkx as nx

    g = interaction_graph(components)
    return [g.nodes[n]["index"] for n in nx.utils.reverse_cuthill_mckee_ordering(g)]


def _force(components, iterations: int = 40) -> list[int]:
    order = _greedy(components)
    hyper = [p for p in event_participants(components).values() if len(p) > 1]
    of = {c: [] for c in range(len(components))}
    for h, parts in enumerate(hyper):
        for c in parts:
            of[c].append(h)
    best, best_cost = order, event_span(components, order)
    for _ in range(iterations):
        pos = {c: i for i, c in enumerate(order)}
        cog = [sum(pos[c] for c in parts) / len(parts) for parts in hyper]
        new = {c: (sum(cog[h] for h in of[c]) / len(of[c]) if of[c] else pos[c]) for c in pos}
        nxt = sorted(pos, key=lambda c: (new[c], pos[c]))
        if nxt == order:
            break
        order = nxt
        cost = event_span(components, order)
        if cost < best_cost:
            best, best_cost = order, cost
    return best


def variable_order(components: Sequence[Automaton], method: str = "force") -> list[int]:
    """The order of the components' variable blocks (indices into ``components``).

    Parameters
    ----------
    components : sequence of Automaton
    method : {"force", "greedy", "rcm", "model"}
        See the module note.
    """
    n = len(components)
    if method == "model" or n <= 1:
        return list(range(n))
    if method == "greedy":
        return _greedy(components)
    if method == "rcm":
        return _rcm(components)
    if method == "force":
        return _force(components)
    raise ValueError(f"unknown variable ordering '{method}' (known: {', '.join(ORDERINGS)})")


# -- event order for chaining ---------------------------------------------------------


def causal_order(components: Sequence[Automaton], events):
    """``events`` (:class:`EventRelation`) sorted by their distance in the *precedence graph*.

    ``e -> f`` when some component has a transition by ``e`` into a state
    where ``f`` is defined; the distance of an event is its breadth-first
    distance from the events enabled in the initial state (unreachable ones
    last, ties in first-seen order).  Chaining forward in this order lets one
    sweep follow a chain of causes; backward chaining uses the reverse.  On the
    transfer line ``tline_8`` backward chaining takes 28 sweeps instead of 49.
    """
    from collections import deque

    # The precedence graph as a boolean matrix over the union of the alphabets, filled per
    # event column with numpy (no loop over transitions, none over the events a column reaches:
    # profisafe's EFA at MAXSEQNO = 20 has 10^5 transitions and 723 automata over 3,132 events,
    # and a Python set of event names per column cost 11 s there). Above DENSE_PRECEDENCE
    # cells the rows are sets of event indices, as much memory as the edges.
    gid: dict[str, int] = {}
    for a in components:
        for e in a.event_names:
            gid.setdefault(e, len(gid))
    names = list(gid)
    n = len(gid)
    dense = n * n <= DENSE_PRECEDENCE  # else one set of event indices a row (memory of the edges)
    succ = np.zeros((n, n), dtype=bool) if dense else [set() for _ in range(n)]
    for a in components:
        if not a.n_events:
            continue
        cols = np.array([gid[e] for e in a.event_names], dtype=np.int64)
        defined = a.delta >= 0
        for j in range(a.n_events):
            col = a.delta[:, j]
            targets = np.unique(col[col >= 0])
            if targets.size:
                hit = cols[defined[targets].any(axis=0)]
                if dense:
                    succ[cols[j], hit] = True
                else:
                    succ[cols[j]].update(hit.tolist())
    dist = {}
    for ev in events:
        if all(components[c].step(components[c].initial, ev.name) is not None for c in ev.participants):
            dist[ev.name] = 0
    seen = np.zeros(len(gid), dtype=bool)
    for x in dist:
        if x in gid:
            seen[gid[x]] = True
    queue = deque(dist)
    while queue:
        x = queue.popleft()
        if x not in gid:
            continue
        row = succ[gid[x]]
        new = np.flatnonzero(row & ~seen) if dense else np.array(sorted(k for k in row if not seen[k]), dtype=np.int64)
        seen[new] = True
        for k in new:
            dist[names[k]] = dist[x] + 1
            queue.append(names[k])
    first = {ev.name: i for i, ev in enumerate(events)}
    return sorted(events, key=lambda ev: (dist.get(ev.name, len(first) + 1), first[ev.name]))


# -- the encoding ---------------------------------------------------------------------


@dataclass(frozen=True)
class EventRelation:
    """The partitioned transition relation of one event.

    Attributes
    ----------
    name : str
    uncontrollable : bool
    participants : tuple of int
        Components that have the event in their alphabet.
    relation : dd.cudd.Function
        ``R_e(x_P, y_P)``, the conjunction of the participants' local relations.
    guard : dd.cudd.Function
        ``exists y_P. R_e``: the states where the event is enabled.
    local_guards : tuple of dd.cudd.Function
        Per participant, the states of that component where it enables the event.
    xs, ys : tuple of str
        The participants' current and next variables.
    identity : dd.cudd.Function
        ``x_P <-> y_P`` bit by bit (the rename between the two copies).
    """

    name: str
    uncontrollable: bool
    participants: tuple[int, ...]
    relation: object
    guard: object
    local_guards: tuple
    xs: tuple[str, ...]
    ys: tuple[str, ...]
    identity: object

    @property
    def never(self) -> bool:
        """The event is enabled in no state of the participants."""
        return self.relation == self.relation.bdd.false


class Encoding:
    """The BDD encoding of the synchronous product of ``components``.

    Parameters
    ----------
    components : sequence of Automaton
    order : str or sequence of int
        A method of :func:`variable_order`, or an explicit order of component indices.
    reordering : bool
        Let CUDD reorder variables dynamically (group sifting).
    memory_estimate : int, optional
        Bytes CUDD sizes its tables and caches for (default: 64 bytes a state of the
        product space, between 32 MiB and 1 GiB).
    check : callable, optional
        Called before each event's relation is built; it may raise to stop the
        construction (the engine's deadline and memory guard: building the relations of
        thousands of events can take longer than the fixpoints).
    """

    def __init__(self, components: Sequence[Automaton], *, order="force", reordering: bool = False,
                 memory_estimate: int | None = None, check=None):
        self.components = tuple(components)
        comps = self.components
        self.order = list(order) if not isinstance(order, str) else variable_order(comps, order)
        if sorted(self.order) != list(range(len(comps))):
            raise ValueError("the variable order must be a permutation of the components")
        self.ordering = order if isinstance(order, str) else "given"
        self.bits = [_bits(a) for a in comps]
        if memory_estimate is None:  # CUDD sizes its tables for this; a small model needs no 1 GiB cache
            memory_estimate = min(1 << 30, max(32 << 20, 64 << sum(self.bits)))
        self.bdd = _cudd.BDD(memory_estimate)
        self.bdd.configure(reordering=False)
        self.x = [tuple(f"x{c}_{k}" for k in range(self.bits[c])) for c in range(len(comps))]
        self.y = [tuple(f"y{c}_{k}" for k in range(self.bits[c])) for c in range(len(comps))]
        names = []
        for c in self.order:
            for xv, yv in zip(self.x[c], self.y[c]):
                names += [xv, yv]
        if names:
            self.bdd.declare(*names)
        self.current = tuple(v for c in self.order for v in self.x[c])
        self.next = tuple(v for c in self.order for v in self.y[c])
        self._lit = {}
        for v in names:
            f = self.bdd.var(v)
            self._lit[v] = (~f, f)
        self.true, self.false = self.bdd.true, self.bdd.false
        self.marked_local = [self._set(c, a.marked) for c, a in enumerate(comps)]
        self.valid_local = [self._set(c, [True] * a.n_states) for c, a in enumerate(comps)]
        self.marked = self._and(self.marked_local)
        self.valid = self._and(self.valid_local)
        self.initial = self.state(tuple(a.initial for a in comps))
        kinds = {}
        for a in comps:
            for e in a.events:
                kinds.setdefault(e.name, e)
        self.events = []
        for ev, parts in event_participants(comps).items():
            if check is not None:
                check()
            self.events.append(self._relation(kinds[ev], parts))
        self.event_index = {r.name: i for i, r in enumerate(self.events)}
        self.causal = causal_order(comps, [r for r in self.events if not r.never])
        if reordering:
            self.bdd.configure(reordering=True)

    # -- building blocks --------------------------------------------------------------

    def _and(self, fs):
        out = self.true
        for f in fs:
            out &= f
        return out

    def cube(self, c: int, q: int, *, primed: bool = False):
        """The BDD of "component ``c`` is in state ``q``" (over its current or next variables)."""
        out = self.true
        names = self.y[c] if primed else self.x[c]
        b = len(names)
        for k, v in enumerate(names):
            out &= self._lit[v][(q >> (b - 1 - k)) & 1]
        return out

    def _set(self, c: int, mask, *, primed: bool = False):
        out = self.false
        for q, m in enumerate(mask):
            if m:
                out |= self.cube(c, q, primed=primed)
        return out

    def _relation(self, event, parts) -> EventRelation:
        rel = self.true
        guard = self.true
        local = []
        for c in parts:
            a = self.components[c]
            j = a.event_index(event.name)
            col = a.delta[:, j]
            t = self.false
            g = self.false
            for q in range(a.n_states):
                q2 = int(col[q])
                if q2 >= 0:
                    cq = self.cube(c, q)
                    t |= cq & self.cube(c, q2, primed=True)
                    g |= cq
            rel &= t
            guard &= g
            local.append(g)
        xs = tuple(v for c in parts for v in self.x[c])
        ys = tuple(v for c in parts for v in self.y[c])
        ident = self.true
        for xv, yv in zip(xs, ys):
            ident &= self._lit[xv][1].equiv(self._lit[yv][1])
        return EventRelation(event.name, event.uncontrollable, tuple(parts), rel, guard, tuple(local), xs, ys, ident)

    def state(self, local: Sequence[int]):
        """The BDD of one product state (a local state index per component)."""
        out = self.true
        for c, q in enumerate(local):
            out &= self.cube(c, int(q))
        return out

    def local_set(self, c: int, states) -> object:
        """The BDD of "component ``c`` is in one of ``states``" (indices)."""
        mask = [False] * self.components[c].n_states
        for q in states:
            mask[q] = True
        return self._set(c, mask)

    # -- images -----------------------------------------------------------------------

    def image(self, s, ev: EventRelation):
        """Successors of the states ``s`` by event ``ev``.

        The rename ``y_P := x_P`` is a second relational product with the
        identity ``x_P <-> y_P`` of the participants' bits: one call into CUDD,
        where ``dd``'s ``let`` (a vector compose over every variable of the
        manager) costs a Python loop over all variables; on the transfer line
        ``tline_10`` this makes reachability 1.5 times faster.
        """
        t = _cudd.and_exists(s, ev.relation, ev.xs)
        return _cudd.and_exists(t, ev.identity, ev.ys) if ev.xs else t

    def preimage(self, s, ev: EventRelation):
        """Predecessors of the states ``s`` by event ``ev``."""
        if not ev.xs:
            return _cudd.and_exists(s, ev.relation, ())
        s2 = _cudd.and_exists(s, ev.identity, ev.xs)
        return _cudd.and_exists(s2, ev.relation, ev.ys)

    def and_exists(self, f, g, names):
        """``exists names. f & g`` in one relational product (CUDD's ``Cudd_bddAndAbstract``).

        With ``g`` the cube of a component's value and ``names`` its
        variables, the cofactor of ``f`` by that value.
        """
        return _cudd.and_exists(f, g, names)

    def post(self, s, events=None):
        """Successors of ``s`` by every event (or by ``events``)."""
        out = self.false
        for ev in self.events if events is None else events:
            if not ev.never:
                out |= self.image(s, ev)
        return out

    def pre(self, s, events=None):
        """Predecessors of ``s`` by every event (or by ``events``)."""
        out = self.false
        for ev in self.events if events is None else events:
            if not ev.never:
                out |= self.preimage(s, ev)
        return out

    # -- predicates -------------------------------------------------------------------

    def predicate(self, bound: Bound):
        """The BDD of a bound predicate (:func:`verifier.model.predicate.bind` on these components)."""

        def walk(node):
            tag = node[0]
            if tag == "const":
                return self.true if node[1] else self.false
            if tag == "not":
                return ~walk(node[1])
            if tag == "and":
                return self._and(walk(n) for n in node[1])
            if tag == "or":
                out = self.false
                for n in node[1]:
                    out |= walk(n)
                return out
            var = bound.variables[node[1]]
            c = var.column
            if tag == "marked":
                return self.marked_local[c]
            values = list(var.values)
            hit = self.local_set(c, [values.index(v) for v in node[2]])
            return ~hit if node[3] else hit

        return walk(bound.ast) & self.valid

    # -- states out of sets -----------------------------------------------------------

    def is_empty(self, s) -> bool:
        return s == self.false

    def pick(self, s) -> tuple[int, ...]:
        """One state of the non-empty set ``s`` (local state indices, component order)."""
        asg = self.bdd.pick(s, care_vars=set(self.current))
        if asg is None:
            raise ValueError("pick from an empty set")
        out = []
        for c in range(len(self.components)):
            q = 0
            for v in self.x[c]:
                q = (q << 1) | int(bool(asg[v]))
            out.append(q)
        return tuple(out)

    def states_array(self, s, limit: int | None = None) -> np.ndarray:
        """The states of ``s`` as rows of local state indices (component order), vectorised.

        The BDD's paths to true are walked once; the variables a path leaves
        free are expanded by numpy (``2**free`` rows per path), so the cost is
        the number of paths plus the number of states, not a Python loop per
        state as :meth:`states_of`.

        Raises
        ------
        ValueError
            ``s`` has more than ``limit`` states.
        """
        k = len(self.components)
        pos = {}  # variable -> (component, bit weight)
        for c in range(k):
            b = len(self.x[c])
            for j, v in enumerate(self.x[c]):
                pos[v] = (c, 1 << (b - 1 - j))
        allv = [v for c in range(k) for v in self.x[c]]
        blocks = []
        total = 0
        stack = [(s, {})]
        while stack:
            g, asg = stack.pop()
            if g == self.false:
                continue
            if g != self.true:
                lo, hi = g.low, g.high
                if g.negated:
                    lo, hi = ~lo, ~hi
                stack.append((hi, {**asg, g.var: True}))
                stack.append((lo, {**asg, g.var: False}))
                continue
            base = np.zeros(k, dtype=np.int64)
            free = []
            for v in allv:
                if v in asg:
                    if asg[v]:
                        c, w = pos[v]
                        base[c] += w
                else:
                    free.append(v)
            total += 1 << len(free)
            if limit is not None and total > limit:
                raise ValueError(f"more than {limit:,} states to enumerate")
            idx = np.arange(1 << len(free), dtype=np.int64)
            rows = np.repeat(base[None, :], idx.size, axis=0)
            for i, v in enumerate(free):
                c, w = pos[v]
                rows[:, c] += ((idx >> i) & 1) * w
            blocks.append(rows)
        out = np.concatenate(blocks) if blocks else np.zeros((0, k), dtype=np.int64)
        sizes = np.array([a.n_states for a in self.components], dtype=np.int64)
        return out[(out < sizes).all(axis=1)] if out.size else out

    def states_of(self, s, limit: int | None = None):
        """Iterate over the states of ``s`` (local state tuples); at most ``limit`` of them."""
        n = 0
        for asg in self.bdd.pick_iter(s, care_vars=set(self.current)):
            out = []
            for c in range(len(self.components)):
                q = 0
                for v in self.x[c]:
                    q = (q << 1) | int(bool(asg[v]))
                out.append(q)
            yield tuple(out)
            n += 1
            if limit is not None and n >= limit:
                return

    # -- exact counts -----------------------------------------------------------------

    def count(self, s) -> int:
        """Exact number of states in ``s`` (a set over the current variables)."""
        return self.count_many([s])[0]

    def count_many(self, sets) -> list[int]:
        """Exact sizes of several sets over the current variables, with one shared memo.

        A node's count depends only on the node, so the sub-BDDs shared by
        the sets (usually most of them: ``Reach`` and ``Reach and guard_e``
        differ only near the participants' levels) are visited once.
        """
        levels = sorted((self.bdd.level_of_var(v), v) for v in self.current)
        pos = {v: i for i, (_, v) in enumerate(levels)}
        n = len(levels)
        one = int(self.true)
        memo: dict[int, tuple[int, int]] = {one: (1, n)}  # regular node id -> (count below, position)
        keep = []  # hold the Function objects so no node id is recycled while counting

        def value(f) -> tuple[int, int]:
            """(count of f over the variables at positions >= p, p) for an edge f."""
            key = int(f)
            reg = key & ~1
            if reg not in memo:
                stack = [f]
                while stack:
                    g = stack[-1]
                    kg = int(g) & ~1
                    if kg in memo:
                        stack.pop()
                        continue
                    lo, hi = g.low, g.high
                    pending = [h for h in (lo, hi) if (int(h) & ~1) not in memo]
                    if pending:
                        stack.extend(pending)
                        keep.extend(pending)
                        continue
                    p = pos[g.var]
                    total = 0
                    for h in (lo, hi):
                        cnt, ph = memo[int(h) & ~1]
                        if int(h) & 1:
                            cnt = (1 << (n - ph)) - cnt
                        total += cnt << (ph - p - 1)
                    memo[kg] = (total, p)
                    stack.pop()
            cnt, p = memo[reg]
            if key & 1:
                cnt = (1 << (n - p)) - cnt
            return cnt, p

        out = []
        for s in sets:
            keep.append(s)
            cnt, p = value(s)
            out.append(cnt << p)
        return out

    def node_count(self) -> int:
        """Live nodes of the manager (CUDD's keys minus dead nodes)."""
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return int(self.bdd.statistics()["n_nodes"])

    def statistics(self) -> dict:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            st = self.bdd.statistics()
        return {"variables": int(st["n_vars"]), "peak_nodes": int(st["peak_live_nodes"]),
                "memory_bytes": int(st["mem"]), "reorderings": int(st["n_reorderings"])}
