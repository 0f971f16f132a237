"""Monolithic synthesis: the supremal controllable nonblocking sublanguage supC.

Definition
----------
For a plant ``G`` and a specification language ``K = Lm(G || E)``,
``supC(K, G)`` is the largest sublanguage ``S ⊆ K`` that is controllable with
respect to ``G`` and *Lm(G)-closed*/nonblocking: ``pre(S) = L(S/G)`` with every
string of ``pre(S)`` extendable to a marked string of ``S`` (Wonham and
Ramadge, 1987).  It exists (controllable languages are closed under union) and
is represented by the automaton of the surviving states of ``G || E``.

Algorithm (the classical fixpoint)
----------------------------------
On the reachable states of ``G || E`` (edges recorded):

1. *bad* := states where a plant enables an uncontrollable event that a
   specification disables (controllability monitors);
2. repeat

   a. *bad* := every state that reaches a bad state by uncontrollable events
      only (backward search over the uncontrollable edges);
   b. *alive* := not bad; remove the alive states from which no alive marked
      state is reachable inside alive (backward search);
   c. stop when (b) removes nothing;
3. the supervisor is the part of *alive* reachable from the initial state
   (empty if the initial state is bad).

Each round is linear in the size of the product; the number of rounds is at
most the number of states and in practice small.  The result is the same
automaton Supremica's monolithic synthesis (controllable + nonblocking)
produces, up to state names (``q1.q2...`` of the product).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import LimitReached
from ..model.automaton import Automaton, ComponentKind
from .controllability import uncontrollable_monitors
from .explore import ReverseGraph, StateSpace, backward, explore
from .product import ProductStateNames, SyncProduct
from ..resources import NO_LIMITS, Limits, Progress

__all__ = ["SynthesisResult", "supcon", "forward_closure"]


@dataclass(frozen=True)
class SynthesisResult:
    """The outcome of :func:`supcon`.

    Attributes
    ----------
    supervisor : Automaton or None
        The supervisor (kind SUPERVISOR); ``None`` if supC is empty.
    k_states, k_transitions : int
        Size of the reachable product ``G || E`` (the automaton of K) when
        ``k_complete``; otherwise of the part explored (states reachable
        without passing through a state that violates controllability).
    controllable : bool
        Whether K itself is controllable with respect to G.
    nonblocking : bool or None
        Whether K itself is nonblocking (trim); None when K was not explored
        whole (``full_k=False`` and K is not controllable).
    rounds : int
        Iterations of the fixpoint.
    complete : bool
        False if a limit stopped the search (then ``supervisor`` is None and
        ``reason`` says why).
    """

    supervisor: Automaton | None
    k_states: int
    k_transitions: int
    controllable: bool
    nonblocking: bool | None
    rounds: int
    seconds: float
    complete: bool = True
    reason: str | None = None
    k_complete: bool = True
    #: The component states (plants, then specifications) of every supervisor state, in its state order.
    local: np.ndarray | None = None

    @property
    def empty(self) -> bool:
        return self.supervisor is None

    @property
    def states(self) -> int:
        return 0 if self.supervisor is None else self.supervisor.n_states

    @property
    def transitions(self) -> int:
        return 0 if self.supervisor is None else self.supervisor.n_transitions

    @property
    def equals_k(self) -> bool:
        """supC = K (nothing had to be removed)."""
        return bool(self.controllable and self.nonblocking)


def forward_closure(space: StateSpace, keep: np.ndarray) -> np.ndarray:
    """States of ``keep`` reachable from state 0 through ``keep`` states (recorded edges)."""
    src, _, dst = space.edges
    sel = keep[src] & keep[dst]
    import scipy.sparse as sparse

    n = space.n_states
    m = sparse.csr_matrix((np.ones(int(sel.sum()), dtype=np.int8), (src[sel], dst[sel])), shape=(n, n))
    indptr, succ = m.indptr.astype(np.int64), m.indices
    from .explore import expand_csr

    seen = np.zeros(n, dtype=bool)
    if not keep[0]:
        return seen
    seen[0] = True
    frontier = np.array([0])
    while frontier.size:
        nxt = expand_csr(indptr, succ, frontier)
        nxt = nxt[~seen[nxt]]
        if nxt.size == 0:
            break
        frontier = np.unique(nxt)
        seen[frontier] = True
    return seen


def supcon(
    plants: Sequence[Automaton],
    specs: Sequence[Automaton],
    *,
    name: str = "supC",
    full_k: bool = False,
    limits: Limits = NO_LIMITS,
    progress: Callable[[Progress], None] | None = None,
) -> SynthesisResult:
    """Supremal controllable nonblocking sublanguage of ``Lm(G || E)`` w.r.t. ``G``.

    Parameters
    ----------
    plants : sequence of Automaton
        The components of G.
    specs : sequence of Automaton
        The components of E (specifications or supervisors).
    name : str
        Name of the supervisor automaton.
    full_k : bool
        Explore all of ``G || E`` (exact figures and nonblocking of K).  By
        default the search does not expand states that violate
        controllability: they are removed anyway, and a state reachable only
        through them cannot be in the supervisor.  On the buffer line of
        ``verifier bench`` (N = 8) this explores about a tenth of K's 8.4
        million states.

    Returns
    -------
    SynthesisResult

    Examples
    --------
    >>> from verifier.model.automaton import Automaton, ComponentKind, Event, EventKind
    >>> u, c = Event("u", EventKind.UNCONTROLLABLE), Event("c")
    >>> g = Automaton.from_transitions("G", ComponentKind.PLANT, [c, u], ["0", "1", "2"], "0",
    ...                                [("0", "c", "1"), ("1", "u", "2"), ("2", "c", "0")])
    >>> e = Automaton.from_transitions("E", ComponentKind.SPEC, [u], ["0"], "0", [])
    >>> supcon([g], [e]).supervisor.n_states   # c must be disabled: only the initial state is left
    1
    """
    t0 = time.monotonic()
    plants, specs = tuple(plants), tuple(specs)
    sp = SyncProduct(plants + specs)
    space = explore(
        sp,
        monitors=uncontrollable_monitors(sp, len(plants)),
        record_edges=True,
        expand_violating=full_k,
        limits=limits,
        progress=progress,
        phase="synthesis",
    )
    if not space.complete:
        return SynthesisResult(None, space.n_states, space.n_transitions, False, False, 0, time.monotonic() - t0, False, space.stop_reason)
    n = space.n_states
    bad = np.zeros(n, dtype=bool)
    bad[space.violations[0]] = True
    controllable = not bad.any()
    k_complete = full_k or controllable
    marked = space.marked()
    unc = [j for j, e in enumerate(sp.events) if e.uncontrollable]
    g_all = ReverseGraph(space)
    g_unc = ReverseGraph(space, unc) if unc else None
    try:
        nonblocking = bool(backward(g_all, marked, limits=limits).all()) if k_complete else None
        rounds = 0
        while True:
            rounds += 1
            if g_unc is not None and bad.any():
                bad = backward(g_unc, bad, limits=limits)
            alive = ~bad
            blocking = alive & ~backward(g_all, marked & alive, allowed=alive, limits=limits)
            if not blocking.any():
                break
            bad |= blocking
    except LimitReached as exc:  # time or memory ran out in a backward pass: no supervisor, an undecided answer
        return SynthesisResult(None, n, space.n_transitions, False, False, 0, time.monotonic() - t0, False, exc.reason)
    if bad[0]:
        return SynthesisResult(None, n, space.n_transitions, controllable, nonblocking, rounds, time.monotonic() - t0, k_complete=k_complete)
    keep = forward_closure(space, ~bad)
    sup = space.to_automaton(name=name, kind=ComponentKind.SUPERVISOR, keep=keep)
    # the supervisor's state names are made of the same rows: one array for both (the AUV's supC: 22 MiB)
    local = sup.states.rows if isinstance(sup.states, ProductStateNames) else np.asarray(space.local)[np.flatnonzero(keep)]
    return SynthesisResult(sup, n, space.n_transitions, controllable, nonblocking, rounds, time.monotonic() - t0,
                           k_complete=k_complete, local=local)
