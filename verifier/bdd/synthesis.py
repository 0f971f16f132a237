"""Monolithic supC by BDDs: the nonblocking controllable fixpoint, symbolically.

Definition
----------
As :mod:`verifier.explicit.synthesis`: for plants ``G`` and specifications
``E``, ``supC(Lm(G || E), G)`` is the largest controllable, nonblocking
sublanguage of ``K = Lm(G || E)``; its automaton is the part of the
reachable states of ``G || E`` that survives the fixpoint below.

Algorithm (Ramadge and Wonham's fixpoint, as the BDD synthesis of Supremica and CIF)
------------------------------------------------------------------------------------
On ``Reach`` (the reachable states of ``G || E``, by chaining):

1. ``Bad`` := states of ``Reach`` where every plant that has an uncontrollable
   event enables it and a specification that has it disables it;
2. repeat

   a. ``Bad`` := states that reach ``Bad`` by uncontrollable events
      (backward chaining over the uncontrollable events' relations, inside ``Reach``);
   b. ``Good`` := ``Reach & ~Bad``; ``Bad |= Good & ~coreach(Marked, Good)``
      (blocking states inside ``Good``);
   c. stop when (b) adds nothing;
3. the supervisor is the part of ``Good`` reachable from the initial state
   through ``Good`` (empty if the initial state is bad).

Restricting every step to ``Reach`` gives the explicit fixpoint's result:
the badness and the coreachability of a reachable state depend only on the
states reachable from it.  The supervisor is a BDD (a set of states of
``G || E``); :meth:`BddSupervisor.to_automaton` enumerates it into an
:class:`~verifier.model.automaton.Automaton` with the explicit engine's state
names (``q1.q2...``) when it is small enough to be listed.

Disabling conditions
--------------------
:func:`disabling_conditions` gives, per controllable event ``e``, the states of
the closed loop where the event is possible and the supervisor disables it:
``D = care & ~Pre_e(S)`` with the *care set* ``care = S & en_e``, where ``S``
is the supC (the controlled system's reachable states) and ``en_e`` says
where ``e`` is possible.  Outside the care set the condition is irrelevant
(the state is not reached, or ``e`` cannot occur), so any predicate that is
true on ``D`` and false on ``A = care & Pre_e(S)`` (where the supervisor
allows ``e``) is a correct guard.  Two care sets:

* ``care="plants"`` (default): ``en_e`` = the plants enable ``e``.  The guard
  alone implements the supervisor: the specifications' own disabling is part
  of it, and the specification automata only need to be *observed*.
* ``care="loop"``: ``en_e`` = every component with ``e`` enables it (plants
  and specifications), as CIF's default simplification against the plant and
  requirement guards: the requirement automata stay in the controlled system
  and disable by themselves; the guard is only what they do not do.  On the
  AUV, whose supC is ``K`` itself, no guard is left.

The predicate is then made small in three steps:

1. **Dropping components** (greedy): for each component in the support of
   ``D | A`` -- specifications first, then plants, so that plant-only
   predicates come out where they exist -- its variables are quantified out
   of both ``D`` and ``A``; if the two stay disjoint, no guard needs that
   component and the quantified sets are kept.  ``D`` and ``A`` only grow, so
   a guard separating the final pair separates the original one.
2. **Care-set simplification** by Coudert and Madre's *restrict*
   (``dd.cudd.restrict``, CUDD's ``Cudd_bddRestrict``) of ``D`` against
   ``D | A``, and of ``A`` likewise (its negation is a guard too); the
   smallest wins (paths, the predicate's disjuncts, then nodes), the unsimplified ``D`` competing
   too (restrict is a heuristic and may grow a BDD).
3. Written as a predicate of :mod:`verifier.model.predicate`: a disjunction
   of the BDD's paths, each a conjunction of ``C in {...}`` atoms.

The greedy order gives *a* small support, not the smallest: a minimum set of
components that separates ``D`` from ``A`` is a set-cover question.
:func:`verify_conditions` checks the result symbolically, at run time: the
closed loop of ``G || E`` in which every controllable event is taken only
where its guard is false has exactly the supC's reachable states and, from
each, exactly the supC's enabled transitions (hence the same language and
marked language).

Limitations
-----------
:func:`supcon` returns the full supC as a state set; a caller that needs an
automaton enumerates it (:meth:`BddSupervisor.to_automaton`), which bounds a
reduced supervisor (:mod:`verifier.explicit.reduction`, run on the
enumerated supC) to supervisors that can be listed.  Symbolic reduction
(Su and Wonham's control congruence computed on BDDs, without enumerating
the supC) is not implemented: the congruence relates pairs of supervisor
states, a relation over two copies of the state variables whose fixpoint
(states with compatible enabling, disabling and marking, closed under
common successors) is quadratic in the supC, and, the compatibility not
being transitive, it needs a cover, not a quotient.  The symbolic output
is the guard table (the disabling conditions), as CIF's.
"""

from __future__ import annotations

import re
import time
from collections.abc import Sequence
from dataclasses import dataclass

import dd.cudd as _cudd
import numpy as np

from ..explicit.product import ProductStateNames
from ..model.automaton import Automaton, ComponentKind
from ..problem import Bounds
from .encoding import Encoding
from .engine import Run, Stopped, chain, coreachable, reachable_states, uncontrollable_states

__all__ = ["BddSupervisor", "DisablingCondition", "GuardCheck", "supcon", "disabling_conditions", "verify_conditions"]


@dataclass(frozen=True)
class BddSupervisor:
    """The outcome of :func:`supcon`.

    Attributes
    ----------
    encoding : Encoding
        The encoding of ``G || E`` the sets live in.
    states_set : dd.cudd.Function or None
        The supervisor's states (a set of states of ``G || E``); None if supC
        is empty or the run was stopped.
    states, transitions : int
        Exact size of the supervisor (0 if empty).
    k_states, k_transitions : int
        Exact size of the reachable ``G || E``.
    controllable, nonblocking : bool or None
        Whether K itself is controllable / nonblocking (None when stopped).
    rounds : int
    seconds : float
    complete : bool
        False when a bound stopped the run (``reason`` says which).
    n_plants : int
        The first ``n_plants`` components of the encoding are the plants.
    """

    encoding: Encoding
    states_set: object
    states: int
    transitions: int
    k_states: int
    k_transitions: int
    controllable: bool | None
    nonblocking: bool | None
    rounds: int
    seconds: float
    complete: bool = True
    reason: str | None = None
    n_plants: int = 0

    @property
    def empty(self) -> bool:
        return self.complete and self.states_set is None

    def to_automaton(self, name: str = "supC", *, max_states: int = 2_000_000, with_local: bool = False):
        """The supervisor as an explicit automaton (kind SUPERVISOR, alphabet of ``G || E``).

        State names are the components' state names joined by ``.`` as the
        explicit engine writes them; the initial state comes first, the others
        in the BDD's enumeration order.  With ``with_local``, returns
        ``(automaton, local)``: ``local[x]`` is the tuple of component states
        of state ``x`` (plants first), as :class:`numpy.ndarray` rows.

        Raises
        ------
        ValueError
            supC is empty, the run was stopped, or it has more than ``max_states`` states.
        """
        if self.states_set is None:
            raise ValueError("no supervisor: " + (self.reason or "supC is empty"))
        if self.states > max_states:
            raise ValueError(f"the supervisor has {self.states:,} states, more than {max_states:,} to enumerate")
        enc = self.encoding
        comps = enc.components
        k = len(comps)
        rows = enc.states_array(self.states_set, limit=max_states)
        init = np.array([a.initial for a in comps], dtype=np.int64)
        rows = np.concatenate([init[None, :], rows[~(rows == init).all(axis=1)]])  # the initial state first
        rows = np.ascontiguousarray(rows)
        keys = rows.view(np.dtype((np.void, 8 * k))).ravel().tolist() if k else [b""]
        index = {key: i for i, key in enumerate(keys)}
        events = []
        seen = set()
        for a in comps:
            for e in a.events:
                if e.name not in seen:
                    seen.add(e.name)
                    events.append(e)
        n = rows.shape[0]
        delta = np.full((n, len(events)), -1, dtype=np.int32)
        for j, e in enumerate(events):
            ok = np.ones(n, dtype=bool)
            nxt = rows.copy()
            for c, a in enumerate(comps):
                if a.has_event(e.name):
                    t = a.delta[rows[:, c], a.event_index(e.name)].astype(np.int64)
                    ok &= t >= 0
                    nxt[:, c] = t
            src = np.flatnonzero(ok)
            if src.size == 0:
                continue
            succ = np.ascontiguousarray(nxt[src]).view(np.dtype((np.void, 8 * k))).ravel().tolist()
            tgt = np.fromiter((index.get(x, -1) for x in succ), dtype=np.int64, count=len(succ))
            hit = tgt >= 0
            delta[src[hit], j] = tgt[hit]
        marked = np.ones(n, dtype=bool)
        for c, a in enumerate(comps):
            marked &= np.asarray(a.marked, dtype=bool)[rows[:, c]]
        names = ProductStateNames(comps, rows)
        # distinct rows (a set), targets in range: nothing to validate, names stay lazy
        aut = Automaton(name, ComponentKind.SUPERVISOR, events, names, 0, delta, marked, validate=False)
        if with_local:
            return aut, rows
        return aut


def _transitions(enc: Encoding, s) -> int:
    """Exact number of transitions between states of ``s``."""
    live = [ev for ev in enc.events if not ev.never]
    return sum(enc.count_many([s & ev.guard & enc.preimage(s, ev) for ev in live])) if live else 0


def supcon(plants: Sequence[Automaton], specs: Sequence[Automaton], bounds: Bounds = Bounds(), *,
           order="force", max_nodes: int | None = None, progress=None) -> BddSupervisor:
    """Supremal controllable nonblocking sublanguage of ``Lm(G || E)`` w.r.t. ``G``, by BDDs.

    Parameters
    ----------
    plants, specs : sequences of Automaton
    bounds : Bounds
        Deadline, memory and ``max_states`` (reachable states of ``G || E``);
        reaching one gives an incomplete result, never an empty supervisor.
    order : str or sequence of int
        Variable ordering (:func:`verifier.bdd.encoding.variable_order`).
    max_nodes : int, optional
        Bound on CUDD's live nodes.

    Examples
    --------
    >>> from verifier.model.automaton import Automaton, ComponentKind, Event, EventKind
    >>> u, c = Event("u", EventKind.UNCONTROLLABLE), Event("c")
    >>> g = Automaton.from_transitions("G", ComponentKind.PLANT, [c, u], ["0", "1", "2"], "0",
    ...                                [("0", "c", "1"), ("1", "u", "2"), ("2", "c", "0")])
    >>> e = Automaton.from_transitions("E", ComponentKind.SPEC, [u], ["0"], "0", [])
    >>> r = supcon([g], [e])
    >>> r.states, r.k_states, r.controllable
    (1, 2, False)
    """
    t0 = time.monotonic()
    plants, specs = tuple(plants), tuple(specs)
    enc = Encoding(plants + specs, order=order)
    run = Run(enc, bounds, progress, max_nodes)
    k_states = k_transitions = 0
    try:
        reach, _, _ = reachable_states(enc, run, phase="synthesis")
        live = [ev for ev in enc.events if not ev.never]
        counts = enc.count_many([reach] + [reach & ev.guard for ev in live])
        k_states, k_transitions = counts[0], sum(counts[1:])
        bad = reach & uncontrollable_states(enc, len(plants))
        controllable = bad == enc.false
        nonblocking = coreachable(enc, run, enc.marked, reach) == reach
        unc = [ev for ev in enc.causal[::-1] if ev.uncontrollable]
        rounds = 0
        while True:
            rounds += 1
            if unc and bad != enc.false:
                bad = chain(enc, run, bad, enc.preimage, reach, "synthesis", events=unc)[0]
            good = reach & ~bad
            blocking = good & ~coreachable(enc, run, enc.marked, good)
            if blocking == enc.false:
                break
            bad |= blocking
        if enc.initial & bad != enc.false:
            return BddSupervisor(enc, None, 0, 0, k_states, k_transitions, controllable, nonblocking, rounds,
                                 time.monotonic() - t0, n_plants=len(plants))
        sup, _, _ = reachable_states(enc, run, within=reach & ~bad, phase="synthesis")
        n, m = enc.count(sup), _transitions(enc, sup)
        return BddSupervisor(enc, sup, n, m, k_states, k_transitions, controllable, nonblocking, rounds,
                             time.monotonic() - t0, n_plants=len(plants))
    except Stopped as exc:
        return BddSupervisor(enc, None, 0, 0, k_states, k_transitions, None, None, 0, time.monotonic() - t0,
                             complete=False, reason=str(exc), n_plants=len(plants))


# -- disabling conditions -------------------------------------------------------------

_BARE = re.compile(r"^[A-Za-z0-9_:.$\-]+$")
_KEYWORDS = {"and", "or", "not", "in", "true", "false", "marked"}


def _quote(name: str) -> str:
    if _BARE.match(name) and name not in _KEYWORDS:
        return name
    if "'" not in name:
        return f"'{name}'"
    if '"' not in name:
        return f'"{name}"'
    raise ValueError(f"cannot quote the name {name!r} in a predicate")


@dataclass(frozen=True)
class DisablingCondition:
    """When the supervisor disables one controllable event.

    Attributes
    ----------
    event : str
    condition : dd.cudd.Function
        The simplified condition over the current variables of ``G || E``.
    predicate : str or None
        The condition in the predicate language (None when it has more than
        ``max_cubes`` disjuncts; ``cubes`` is then -1).
    cubes : int
        Disjuncts of ``predicate``: the BDD's paths to true read one component at a
        time (:func:`_component_cubes`).
    components : tuple of str
        The components the condition mentions.
    plant_only : bool
        Whether those are all plants.
    states : int
        Closed-loop states where the event is disabled.
    nodes : int
        BDD nodes of ``condition``.
    nodes_before, cubes_before : int
        Nodes and disjuncts of the unsimplified condition ``D`` (``cubes_before`` -1 beyond ``max_cubes``).
    components_before : int
        Components ``D`` depends on.
    """

    event: str
    condition: object
    predicate: str | None
    cubes: int
    components: tuple[str, ...]
    plant_only: bool
    states: int
    nodes: int = 0
    nodes_before: int = 0
    cubes_before: int = 0
    components_before: int = 0


@dataclass(frozen=True)
class GuardCheck:
    """The outcome of :func:`verify_conditions`.

    Attributes
    ----------
    holds : bool or None
        The guarded closed loop equals the supC's (None: a bound stopped the check).
    reason : str
    states : int
        Reachable states of the guarded closed loop.
    """

    holds: bool | None
    reason: str
    states: int = 0


def _mentioned(enc: Encoding, f) -> list[int]:
    support = enc.bdd.support(f)
    return [c for c in range(len(enc.components)) if any(v in support for v in enc.x[c])]


def _care_enabled(enc: Encoding, ev, n_plants: int, care: str):
    if care == "loop":
        return ev.guard
    en = enc.true
    for c, g in zip(ev.participants, ev.local_guards):
        if c < n_plants:
            en &= g
    return en


def _separate(enc: Encoding, d, a, n_plants: int):
    """Quantify out, greedily, the components no guard separating ``d`` from ``a`` needs (specifications first)."""
    for c in sorted(_mentioned(enc, d | a), key=lambda c: (c < n_plants, -c)):
        d2, a2 = enc.bdd.exist(list(enc.x[c]), d), enc.bdd.exist(list(enc.x[c]), a)
        if d2 & a2 == enc.false:
            d, a = d2, a2
    return d, a


def _smallest(enc: Encoding, d, a, max_cubes: int):
    """The smallest of ``d``, ``restrict(d, d | a)`` and ``~restrict(a, d | a)`` (paths, then nodes)."""
    care = d | a
    best = None
    for f in (d, _cudd.restrict(d, care), ~_cudd.restrict(a, care)):
        cubes = _component_cubes(enc, f, max_cubes)
        key = (len(cubes) if cubes is not None else max_cubes + 1, f.dag_size)
        if best is None or key < best[0]:
            best = (key, f, cubes)
    return best[1], best[2]


def _component_cubes(enc: Encoding, f, limit: int):
    """Paths of ``f`` to true, read one *component* at a time: lists of ``(component, values)`` atoms.

    At each step the top variable's component ``c`` is split by its local states: the
    valid values of ``c`` whose cofactors are the same function share one atom
    ``c in {values}`` (a multi-valued decision, as an MDD), so a condition on a
    component's state costs one disjunct per distinct continuation, not one per
    binary path.  None beyond ``limit`` paths."""
    comp_of = {v: c for c in range(len(enc.components)) for v in enc.x[c]}
    memo: dict = {}

    def walk(g):
        if g == enc.false:
            return []
        if g == enc.true:
            return [()]
        key = int(g)
        if key in memo:
            return memo[key]
        c = comp_of[g.var]
        bits = enc.x[c]
        b = len(bits)
        groups: dict = {}
        for q in range(enc.components[c].n_states):
            h = enc.bdd.let({v: bool((q >> (b - 1 - k)) & 1) for k, v in enumerate(bits)}, g)
            if h != enc.false:
                groups.setdefault(int(h), (h, []))[1].append(q)
        out = []
        for h, vals in groups.values():
            for rest in walk(h):
                out.append(((c, tuple(vals)), *rest))
                if len(out) > limit:
                    raise OverflowError
        memo[key] = out
        return out

    try:
        return walk(f)
    except OverflowError:
        return None


def _atoms_text(enc: Encoding, cube) -> str:
    atoms = []
    for c, vals in cube:
        a = enc.components[c]
        if len(vals) == a.n_states:
            continue
        name = _quote(a.name)
        if len(vals) == 1:
            atoms.append(f"{name} == {_quote(a.states[vals[0]])}")
        else:
            atoms.append(f"{name} in {{{', '.join(_quote(a.states[q]) for q in vals)}}}")
    return " and ".join(atoms) if atoms else "true"


def _text(enc: Encoding, cubes) -> str | None:
    if cubes is None:
        return None
    return " or ".join(f"({t})" if len(cubes) > 1 and " and " in t else t
                       for t in (_atoms_text(enc, c) for c in cubes)) or "false"


def disabling_conditions(sup: BddSupervisor, *, max_cubes: int = 256, care: str = "plants",
                         simplify: bool = True) -> list[DisablingCondition]:
    """For every controllable event the supervisor disables somewhere, the condition under which it does.

    Parameters
    ----------
    sup : BddSupervisor
    max_cubes : int
        Paths beyond which a condition is not written as a predicate.
    care : {"plants", "loop"}
        Where the condition must be exact: the closed-loop states where the plants
        enable the event (the guard alone implements the supervisor), or where every
        component with the event enables it (the specifications stay in the loop, as
        in CIF).  See the module note.
    simplify : bool
        Drop components and simplify against the care set (False: Coudert-Madre
        restrict against the care set only, the conditions of the previous release).

    Raises
    ------
    ValueError
        supC is empty, the synthesis was stopped, or ``care`` is unknown.
    """
    if sup.states_set is None:
        raise ValueError("no supervisor: " + (sup.reason or "supC is empty"))
    if care not in ("plants", "loop"):
        raise ValueError(f"care must be 'plants' or 'loop', not {care!r}")
    enc = sup.encoding
    s = sup.states_set
    comps = enc.components
    out = []
    for ev in enc.events:
        if ev.uncontrollable:
            continue  # an event no state enables (``never``) is disabled wherever the plants enable it
        where = s & _care_enabled(enc, ev, sup.n_plants, care)
        allowed = where & enc.preimage(s, ev)
        disabled = where & ~allowed
        if disabled == enc.false:
            continue
        before = _component_cubes(enc, disabled, max_cubes)
        n_before = len(_mentioned(enc, disabled))
        if simplify:
            d, a = _separate(enc, disabled, allowed, sup.n_plants)
            cond, cubes = _smallest(enc, d, a, max_cubes)
        else:
            cond = _cudd.restrict(disabled, where)
            cubes = _component_cubes(enc, cond, max_cubes)
        mentioned = _mentioned(enc, cond)
        out.append(DisablingCondition(ev.name, cond, _text(enc, cubes), len(cubes) if cubes is not None else -1,
                                      tuple(comps[c].name for c in mentioned),
                                      all(c < sup.n_plants for c in mentioned), enc.count(disabled),
                                      cond.dag_size, disabled.dag_size,
                                      len(before) if before is not None else -1, n_before))
    return out


def verify_conditions(sup: BddSupervisor, conditions: Sequence[DisablingCondition], *,
                      deadline: float | None = None) -> GuardCheck:
    """Whether ``G || E`` guarded by ``conditions`` has the supC's closed loop, symbolically.

    A controllable event with a condition is taken only where its condition is
    false.  The guarded loop's reachable states (forward fixpoint from the initial
    state) must be the supC's, and from them every event's enabled transitions
    must be the supC's: ``R & guard_e & ~cond_e == S & guard_e & Pre_e(S)``.  The
    automata are deterministic, so equal states and equal enabled transitions give
    equal languages and marked languages.  The conditions must be exact where the
    event is possible in the loop (both care sets of :func:`disabling_conditions` are).

    Returns
    -------
    GuardCheck
    """
    if sup.states_set is None:
        raise ValueError("no supervisor: " + (sup.reason or "supC is empty"))
    enc = sup.encoding
    s = sup.states_set
    by_event = {d.event: d.condition for d in conditions}
    live = [ev for ev in enc.events if not ev.never]
    allowed = {ev.name: (~by_event[ev.name] if ev.name in by_event else enc.true) for ev in live}
    reach = enc.initial
    while True:  # chaining: each event's image joins before the next event's
        if deadline is not None and time.monotonic() > deadline:
            return GuardCheck(None, "time limit reached")
        old = reach
        for ev in live:
            reach |= enc.image(reach & allowed[ev.name], ev) & enc.valid
        if reach == old:
            break
    n = enc.count(reach)
    if reach != s:
        extra, missing = enc.count(reach & ~s), enc.count(s & ~reach)
        return GuardCheck(False, f"the guarded closed loop reaches {n:,} states: {extra:,} outside the supC, "
                                 f"{missing:,} of the supC's missed", n)
    for ev in live:
        if reach & ev.guard & allowed[ev.name] != s & ev.guard & enc.preimage(s, ev):
            return GuardCheck(False, f"the guarded closed loop and the supC enable '{ev.name}' in different states", n)
    return GuardCheck(True, f"the guarded closed loop equals the supC ({n:,} states, the same enabled transitions)", n)
