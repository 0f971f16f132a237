"""Explicit meet-in-the-middle search: is a marked state reachable from one given state?

Idea
----
A livelock counterexample claims that no marked state of the product can be
reached from the end state ``s`` of its trace.  The reference checker
(:func:`verifier.model.trace.check_counterexample`) decides it by a plain
forward search from ``s``, within a budget; on a transfer line grown to
``N = 20`` the states reachable from ``s`` number about 10^20 and no forward
search ends.  But the states that *reach* a marked state may be few (on the
blocking lines, two), and a backward search from the marked states ends at
once.  This module alternates the two, one breadth-first layer each in turn,
on explicit states (tuples of local state indices):

* forward: ``F`` grows from ``{s}`` by the successors, so every state of ``F``
  is reachable from ``s``;
* backward: ``B`` grows from the marked states by the predecessors, so every
  state of ``B`` reaches a marked state.  Predecessors are taken over the
  whole product state space (the automata's inverse transitions), reachable
  from the initial state or not; that is what the question needs.

``F & B`` not empty: a marked state is reachable from ``s``.  Either frontier
empty while ``F & B`` is empty: no marked state is reachable (``F`` complete is
the forward closure and holds no state of ``B``, which holds every marked
state; ``B`` complete is the set of all states that reach a marked state and
does not hold ``s``).  The cost is at most twice the cheaper side's.

It is the explicit twin of the BDD fixpoints of :mod:`verifier.bdd.settle`
and shares no code with them nor with the explicit engine
(:mod:`verifier.explicit`): it is written on :class:`~verifier.model.automaton.Automaton`
alone, as the reference checker is, so it may settle the claims of the BDD
engine (whose own encoding must not confirm them) and of the engines built on
explicit exploration alike.

The end region
--------------
On a grown line even the backward side can be large: it runs over the whole
product state space, reachable or not, and many unreachable states reach a
marked one.  :func:`marked_reachable_local` first searches *subsystems*: the
components unmarked in ``s`` (one of them stays unmarked for ever if the claim
holds), then those and their neighbours in the interaction graph (components
that share an event), one ring at a time.  A subsystem ``C'`` started in
``s`` restricted to ``C'`` over-approximates the projection of the whole
system: every run of the product, restricted to the events of ``C'``, is a run
of ``C'`` (events shared with components outside ``C'`` are only less
constrained), and a marked state of the product is marked in ``C'``.  So "no
marked state of ``C'`` is reachable" proves the claim.  The converse does not
hold (the outside may forbid what ``C'`` allows): a subsystem that reaches a
marked state proves nothing, the ring grows, and only the whole product's
search may refute a claim.

Limitations
-----------
Plain Python sets of tuples: about 10^5 to 10^6 states a second on a few
components, and about 100 bytes per state and component; ``max_states`` bounds
``|F| + |B|``.  The marked states of the product are enumerated as the
product of each component's marked states, so a product with many marked
states (``max_states`` or more) is left to the forward side alone.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Sequence
from dataclasses import dataclass

from .automaton import Automaton

__all__ = ["Meeting", "marked_reachable", "marked_reachable_local"]


@dataclass(frozen=True)
class Meeting:
    """The answer of :func:`marked_reachable`.

    Attributes
    ----------
    reachable : bool or None
        A marked state is reachable (True), none is (False), a bound came first (None).
    reason : str
        How it was decided, or the bound that stopped it.
    forward, backward : int
        States found by each side.
    direction : str or None
        ``"meet"``, ``"forward"`` or ``"backward"`` (the side that completed); None if undecided.
    """

    reachable: bool | None
    reason: str
    forward: int = 0
    backward: int = 0
    direction: str | None = None


def _moves(comps: Sequence[Automaton]):
    """Per event: its participants ``(index, forward table, inverse table)``."""
    names: dict[str, None] = {}
    for a in comps:
        for e in a.events:
            names.setdefault(e.name, None)
    out = []
    for name in names:
        parts = []
        for i, a in enumerate(comps):
            if not a.has_event(name):
                continue
            col = a.delta[:, a.event_index(name)].tolist()
            inv: dict[int, list[int]] = {}
            for q, t in enumerate(col):
                if t >= 0:
                    inv.setdefault(t, []).append(q)
            parts.append((i, col, inv))
        out.append(parts)
    return out


def _successors(s, moves):
    for parts in moves:
        nxt = list(s)
        for i, col, _ in parts:
            t = col[s[i]]
            if t < 0:
                break
            nxt[i] = t
        else:
            yield tuple(nxt)


def _predecessors(s, moves):
    for parts in moves:
        choices = []
        for i, _, inv in parts:
            src = inv.get(s[i])
            if not src:
                break
            choices.append(src)
        else:
            idx = [i for i, _, _ in parts]
            for pick in itertools.product(*choices):
                prv = list(s)
                for i, q in zip(idx, pick):
                    prv[i] = q
                yield tuple(prv)


def marked_reachable(components: Sequence[Automaton], state: Sequence[int], *, max_states: int = 2_000_000,
                     deadline: float | None = None, limits=None) -> Meeting:
    """Whether a marked state of the product of ``components`` is reachable from ``state``.

    Parameters
    ----------
    components : sequence of Automaton
    state : sequence of int
        The local state index of each component (order of ``components``).
    max_states : int
        Bound on the states both sides hold together.
    deadline : float, optional
        ``time.monotonic()`` value after which the search stops undecided.
    limits : verifier.resources.Limits, optional
        Checked every few thousand states (deadline, memory guard).

    Returns
    -------
    Meeting

    Examples
    --------
    >>> from verifier.model.automaton import Automaton, ComponentKind, Event
    >>> a, b = Event("a"), Event("b")
    >>> g = Automaton.from_transitions("G", ComponentKind.PLANT, [a, b], ["0", "1", "2"], "0",
    ...                                [("0", "a", "1"), ("1", "b", "1"), ("0", "b", "2")], marked=["2"])
    >>> marked_reachable([g], (0,)).reachable, marked_reachable([g], (1,)).reachable
    (True, False)
    """
    comps = tuple(components)
    start = tuple(int(q) for q in state)
    if len(start) != len(comps) or any(not 0 <= q < a.n_states for q, a in zip(start, comps)):
        raise ValueError("the state must give one valid local state index per component")
    moves = _moves(comps)
    fwd = {start}
    f_front = [start]
    marked_local = [[q for q in range(a.n_states) if a.marked[q]] for a in comps]
    n_marked = 1
    for m in marked_local:
        n_marked *= len(m)
    backward_on = n_marked < max_states
    bwd = set(itertools.product(*marked_local)) if backward_on else set()
    b_front = list(bwd)
    work = 0

    def stopped() -> str | None:
        if len(fwd) + len(bwd) > max_states:
            return f"more than {max_states:,} states in the two searches"
        if deadline is not None and time.monotonic() > deadline:
            return "time limit reached"
        if limits is not None:
            return limits.exceeded(0)
        return None

    def answer(r, why, direction):
        return Meeting(r, why, len(fwd), len(bwd), direction)

    if start in bwd:
        return answer(True, "the state is marked", "meet")
    met = "a marked state is reachable (the forward and backward explicit searches met, {} + {} states)"

    def layer(front, step, mine, other):
        """One layer of ``front`` by ``step`` into ``mine``: ``(next front, None)``, or ``(None, answer)``."""
        nonlocal work
        nxt = []
        for s in front:
            for t in step(s, moves):
                if t in other:
                    return None, answer(True, met.format(f"{len(fwd):,}", f"{len(bwd):,}"), "meet")
                if t not in mine:
                    mine.add(t)
                    nxt.append(t)
            work += 1
            if work % 2048 == 0 and (why := stopped()):
                return None, answer(None, f"the explicit search stopped: {why}", None)
        return nxt, None

    while True:
        f_front, done = layer(f_front, _successors, fwd, bwd)  # one forward layer
        if done is not None:
            return done
        if not f_front:
            return answer(False, f"no marked state is reachable (the forward explicit search from the state is complete: "
                                 f"{len(fwd):,} states)", "forward")
        if why := stopped():
            return answer(None, f"the explicit search stopped: {why}", None)
        if not backward_on:
            continue
        b_front, done = layer(b_front, _predecessors, bwd, fwd)  # one backward layer
        if done is not None:
            return done
        if not b_front:
            return answer(False, f"no marked state is reachable (the backward explicit search from the marked states "
                                 f"is complete: {len(bwd):,} states, the state not among them)", "backward")
        if why := stopped():
            return answer(None, f"the explicit search stopped: {why}", None)


def marked_reachable_local(components: Sequence[Automaton], state: Sequence[int], *, max_states: int = 2_000_000,
                           deadline: float | None = None, limits=None) -> Meeting:
    """:func:`marked_reachable`, tried first on subsystems around the components unmarked in ``state``.

    A subsystem in which no marked state is reachable from ``state`` proves that none is
    reachable in the product (see the module note); otherwise the next ring of neighbours
    joins, up to the whole product, whose answer is final.  The whole product is tried
    first on an eighth of ``max_states`` (one side may be tiny), each subsystem on a
    quarter, the whole product last on all of it.  Parameters and result as
    :func:`marked_reachable` (the reason names the subsystem that decided).
    """
    comps = tuple(components)
    start = tuple(int(q) for q in state)
    if len(start) != len(comps) or any(not 0 <= q < a.n_states for q, a in zip(start, comps)):
        raise ValueError("the state must give one valid local state index per component")
    by_event: dict[str, list[int]] = {}
    for i, a in enumerate(comps):
        for e in a.events:
            by_event.setdefault(e.name, []).append(i)
    neighbours = [sorted({j for e in a.events for j in by_event[e.name]} - {i}) for i, a in enumerate(comps)]
    region = {i for i, a in enumerate(comps) if not a.marked[start[i]]}
    if not region:
        return Meeting(True, "the state is marked", direction="meet")
    # the whole product first, on an eighth of the budget: when one side is tiny (the backward side
    # of a blocking line holds two states) it decides at once, where a subsystem, less constrained,
    # may have a large backward side
    m = marked_reachable(comps, start, max_states=max(1, max_states // 8), deadline=deadline, limits=limits)
    if m.reachable is not None or (deadline is not None and time.monotonic() > deadline):
        return m
    while len(region) < len(comps):
        idx = sorted(region)
        m = marked_reachable([comps[i] for i in idx], [start[i] for i in idx], max_states=max(1, max_states // 4),
                             deadline=deadline, limits=limits)
        if m.reachable is False:
            names = ", ".join(comps[i].name for i in idx[:6]) + (", ..." if len(idx) > 6 else "")
            return Meeting(False, f"{m.reason} in the subsystem of {len(idx)} of the {len(comps)} components "
                                  f"around the unmarked ones ({names}), which over-approximates the product",
                           m.forward, m.backward, m.direction)
        if m.reachable is None and (deadline is not None and time.monotonic() > deadline):
            return m
        ring = {j for i in region for j in neighbours[i]} - region
        if not ring:  # a group sharing no event with the others: only the whole product decides
            break
        region |= ring
    return marked_reachable(comps, start, max_states=max_states, deadline=deadline, limits=limits)
