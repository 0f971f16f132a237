"""IC3 / property-directed reachability in the style of IC3ref.

Idea
----
Bradley, "SAT-based model checking without unrolling" (VMCAI 2011); Een,
Mishchenko, Brayton, "Efficient implementation of property directed
reachability" (FMCAD 2011); the structure follows Bradley's reference
implementation IC3ref (``IC3.cpp``).  IC3 keeps a sequence of frames
``F_0 = I, F_1, ..., F_k``, each a set of clauses over the state atoms, with
``F_i`` over-approximating the states reachable in at most ``i`` steps,
``F_i ∧ T ⇒ F_{i+1}'`` and ``F_i ⊆ P`` for ``i < k``.

* :meth:`IC3.check` -- the top loop (required): :meth:`IC3.strengthen` the
  frontier until ``F_k ∧ ¬P`` is unsatisfiable, open frame ``k+1``,
  :meth:`IC3.propagate` clauses forward; when some frame has no clause of its
  own left, ``F_i = F_{i+1}`` is an inductive invariant.
* :meth:`IC3.strengthen` -- find a state of ``F_k`` violating ``P``, *lift* it
  to a cube of bad states with an unsat core (:meth:`IC3.lift_bad`,
  heuristic), and block it.
* :meth:`IC3.block` -- proof obligations ``(cube, level)`` in a priority queue,
  lowest level first (required for termination; IC3ref orders by level, then
  depth).  An obligation is discharged by a *consecution* query
  ``F_{i-1} ∧ ¬c ∧ T ∧ c'`` (:meth:`IC3.consecution`); a predecessor becomes
  an obligation one level down; a predecessor in ``F_0`` is a counterexample.
  A blocked obligation is re-enqueued one level up (heuristic, Een et al.).
* :meth:`IC3.generalize` -- the unsat core of the primed cube (required for
  efficiency), then literal dropping (:meth:`IC3.mic`, IC3ref's ``mic`` with
  ``micAttempts``, heuristic): atoms are tried lowest activity first (an
  atom's activity counts the learnt cubes it occurs in, decayed by 0.99 per
  cube; IC3ref's literal order), each attempt a :meth:`IC3.ctg_down`
  (Hassan, Bradley, Somenzi, "Better generalization in IC3", FMCAD 2013):
  a counterexample to generalisation is *joined* into the cube, or, with
  ``max_ctgs > 0``, blocked first if it is inductive one frame down; then the
  clause is pushed to the highest level where it is still relatively inductive.
* :meth:`IC3.widen` -- group widening (heuristic) for the components an
  encoding names in ``widen_components`` (the joint system with a battery:
  manager, whereabouts, both battery bounds): a learnt cube's atom
  ``(c, q)`` becomes the negative atoms "``c`` not in ``q'``" of every other
  state, and the unsat core of one consecution query keeps only the needed
  ones, so a lemma blocks "``c`` in a set of states" (an interval of the
  battery counter) instead of one state at a time.  Cubes then hold negative
  atoms ``(c, ~q)`` (:func:`verifier.sat.encoding.negated_atom`).  It turned
  fig6_3's battery passes from ``unknown`` after 400 s into proofs in about
  10 s (``docs/benchmarks.md``); ``wide_mic`` (off, measured no better) drops
  whole groups inside ``mic`` on the widened cube instead.
* :meth:`IC3.propagate` -- clause pushing: a clause of ``F_i`` whose primed
  copy follows from ``F_i ∧ T`` moves to ``F_{i+1}``.

One solver per frame (IC3ref's ``consecution`` solvers): solver ``i`` holds
``T`` guarded by an activation literal (required: the transition relation of
a product is partial, and a state without successors -- a deadlock -- must
still be found by ``F_k ∧ ¬P``), the validity of the one-hot encoding at both times, the clauses of
``F_j`` for ``j ≥ i`` (frames are delta-encoded: a clause is stored at the
highest level where it holds) and, once frame ``i`` is below the frontier,
``P``.  Temporary clauses (``¬c`` in consecution) are guarded by a fresh
activation literal that is retired afterwards.  Strengthening lemmas (the
sub-product invariants of :func:`verifier.sat.encoding.subproduct_lemmas`) sit in
every solver, at both times: IC3ref's "infinity" frame.

States are full one-hot assignments; cubes are sets of atoms ``(c, q)``;
the clause of a cube is the disjunction of its negated atoms.

Limitations (roughly in descending order)
------------------------------------------
* Widening depends on the variable numbering like the rest of IC3: the same
  battery pass took 8 s or 33 s after a change of the order clauses were
  built in; the engine's sub-product lemmas made it not converge (the battery
  runner leaves them out).
* Predecessor lifting is structural and per event (:meth:`IC3.lift_predecessor`):
  a component is either fixed or free in a cube, never "in one of these
  states", so a lifted cube can be larger than necessary (no core-based
  lifting through the transition relation: it would have to keep the event
  enabled in every state of the cube, the relation being partial).
* CTG *blocking* is off by default (``max_ctgs=0``; IC3ref uses 3): measured
  on the benchmark set (docs/sat.md) it makes IC3 slower, ``tline_6``
  controllability ``unknown`` after 30 s and a mission proof 2.5 times
  slower; the joins of ``ctg_down`` are kept (they turn ``dreitueren``
  deadlock freedom from ``unknown`` into a 0.6 s proof).
* Deep, wide state spaces whose invariant is not local (deadlock freedom of
  ``ipc_lswitch_sup``, ``tline_6``, ``agv`` without lemmas) still stay
  ``unknown`` after 30 s; the joins slow the mission ``no-stall`` proof.
* Counterexamples are not shortest; :mod:`verifier.sat.engine` re-runs BMC
  up to their length to shorten them.
* The assumption order of consecution queries is the atoms' order (activity
  order, either way, measured slower with CaDiCaL); pushed clauses are not
  core-reduced (IC3ref does; measured without effect here); no frame ``k+1``.
"""

from __future__ import annotations

import heapq
import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass

from pysat.solvers import Solver

from ..errors import VerifierError
from ..result import Proof
from .encoding import atom_holds, negated_atom
from .lemmas import NO_LEMMAS, Lemmas
from .problem import SafetyProblem
from .solver import DEFAULT_SOLVER, EngineResult, Timeout, solve_until
from ..resources import Progress
from ..result import Verdict

__all__ = ["IC3", "check_ic3", "shrink_invariant"]


@dataclass
class _Obligation:
    cube: frozenset
    level: int
    depth: int
    succ: _Obligation | None  # the obligation this state leads to
    event: int | None  # the event from this state into succ's cube


class _Counterexample(VerifierError):
    def __init__(self, events):
        self.events = events


class IC3:
    """One IC3 run on a safety problem (use :func:`check_ic3`).

    Parameters
    ----------
    problem : SafetyProblem
    lemmas : Lemmas
    solver : str
    deadline : float or None
    max_frames : int
    mic_attempts : int
        Failed literal-dropping attempts before generalisation stops (IC3ref: 3).
    max_ctgs : int
        CTGs blocked in a row in one :meth:`ctg_down` before joining (IC3ref's
        ``maxCTGs`` is 3; 0 here, measured better: joins only).
    ctg_depth : int
        Recursion depth of :meth:`mic` up to which :meth:`ctg_down` handles
        CTGs (IC3ref's ``maxDepth``: 1); 0 is plain ``down`` without joins.
    activity : bool
        Drop low-activity atoms first (IC3ref's literal order); else atom order.
    lift : bool
        Lift predecessors to cubes (:meth:`lift_predecessor`, heuristic).
    widen : bool
        Widen the atoms of the encoding's ``widen_components`` in learnt
        cubes to sets of states (:meth:`widen`, heuristic); without such
        components (every encoding but the joint system with a battery) it
        does nothing.
    """

    def __init__(
        self,
        problem: SafetyProblem,
        *,
        lemmas: Lemmas = NO_LEMMAS,
        solver: str = DEFAULT_SOLVER,
        deadline: float | None = None,
        max_frames: int = 200,
        mic_attempts: int = 3,
        max_ctgs: int = 0,
        ctg_depth: int = 1,
        activity: bool = True,
        lift: bool = True,
        widen: bool = True,
        wide_mic: bool = False,
        progress: Callable[[Progress], None] | None = None,
    ):
        self.problem = problem
        self.lift = lift
        self.widen_components = frozenset(getattr(problem.encoding, "widen_components", ())) if widen else frozenset()
        self.wide_mic = wide_mic
        self.progress = progress
        self._t0 = time.monotonic()
        self.enc = enc = problem.encoding
        self.solver_name = solver
        self.deadline = deadline
        self.max_frames = max_frames
        self.mic_attempts = mic_attempts
        self.max_ctgs = max_ctgs
        self.ctg_depth = ctg_depth
        self.use_activity = activity
        self.activity: dict = {}  # atom -> activity (IC3ref's HeuristicLitOrder, decayed by bump growth)
        self._bump = 1.0
        self.lemmas = tuple(lemmas.cubes)
        self.init = enc.initial_state()
        self.p0, pdefs = enc.formula(problem.good, 0)
        # T is guarded (required): a bad state without successors must stay visible to F_k ∧ ¬P
        self.t_act = enc.pool.id(("ic3-T", 0))
        base = enc.constants() + enc.valid(0) + enc.guarded_step(0, self.t_act) + enc.valid(1) + pdefs
        base += [enc.clause_lits(cb, 0) for cb in self.lemmas]
        base += [enc.clause_lits(cb, 1) for cb in self.lemmas]
        self._base = base
        self.clauses = 0
        self.solvers: list[Solver] = []
        self.frames: list[list[frozenset]] = [[]]  # frames[i]: cubes blocked at level i (delta)
        self.k = 0
        self.stats = {"queries": 0, "obligations": 0, "learnt": 0, "mic_drops": 0, "pushed": 0, "ctgs": 0, "joins": 0,
                      "widened": 0, "widen_values_dropped": 0}
        self._act = itertools.count()
        lift = enc.constants() + enc.valid(0) + pdefs + [enc.clause_lits(cb, 0) for cb in self.lemmas]
        self.lifter = Solver(name=solver, bootstrap_with=lift)
        self.clauses += len(lift)
        self._counter = itertools.count()

    # -- solvers ---------------------------------------------------------------------

    def close(self) -> None:
        for s in self.solvers:
            s.delete()
        self.lifter.delete()

    def _new_frame(self) -> None:
        s = Solver(name=self.solver_name, bootstrap_with=self._base)
        self.clauses += len(self._base)
        if not self.solvers:  # frame 0 is the initial state
            init = self.enc.initial(0)
            s.append_formula(init)
            self.clauses += len(init)
        self.solvers.append(s)
        self.frames.append([])

    def _solve(self, s: Solver, assumptions) -> bool:
        self.stats["queries"] += 1
        r = solve_until(s, assumptions, self.deadline)
        if r is None:
            raise Timeout()
        return r

    def _contains_init(self, cube) -> bool:
        init = self.init
        return all(init[c] == q if q >= 0 else init[c] != ~q for c, q in cube)

    def _state_cube(self, arr, t: int) -> frozenset:
        return frozenset(enumerate(self.enc.state_at(arr, t)))

    # -- queries ---------------------------------------------------------------------

    def consecution(self, level: int, cube: frozenset):
        """Is ``F_level ∧ ¬cube ∧ T ∧ cube'`` unsatisfiable?

        Returns ``(True, core)`` with the atoms of ``cube`` whose primed
        literals are in the unsat core, or ``(False, (pred, event))`` with a
        predecessor state cube in ``F_level`` and the event of the step.
        """
        enc = self.enc
        s = self.solvers[level]
        act = enc.pool.id(("ic3-act", next(self._act)))
        s.add_clause([-act] + enc.clause_lits(cube, 0))
        self.clauses += 1
        atoms = sorted(cube)
        primed = enc.cube_lits(atoms, 1)
        try:
            sat = self._solve(s, [act, self.t_act] + primed)
            if sat:
                arr = enc.model_array(s.get_model())
                return False, (self._state_cube(arr, 0), enc.event_at(arr, 0))
            core = set(s.get_core() or ())
            return True, frozenset(a for a, lit in zip(atoms, primed) if lit in core)
        finally:
            s.add_clause([-act])
            self.clauses += 1

    def lift_bad(self, state_cube: frozenset) -> frozenset:
        """Shrink a bad state to a cube all of whose states violate P (unsat core, heuristic)."""
        enc = self.enc
        atoms = sorted(state_cube)
        lits = enc.cube_lits(atoms, 0)
        if self._solve(self.lifter, [self.p0] + lits):  # pragma: no cover - the state is bad
            raise AssertionError("IC3: lifting a state that satisfies the property")
        core = set(self.lifter.get_core() or ())
        out = frozenset(a for a, lit in zip(atoms, lits) if lit in core)
        return out if out else state_cube

    def lift_predecessor(self, pred: frozenset, event: int, succ: frozenset) -> frozenset:
        """Drop the atoms of a predecessor state that its step into ``succ`` does not depend on.

        For one event the step is a product of per-component steps, so lifting
        is structural (no SAT call): a component outside the event's alphabet
        keeps its state and is needed only if ``succ`` constrains it; a
        participant is needed unless every one of its states enables the event
        and lands where ``succ`` wants it.  Every state of the lifted cube has
        the event enabled and a successor in ``succ`` (required for soundness
        of the counterexample chain).
        """
        enc = self.enc
        want = dict(succ)
        state = dict(pred)
        parts = set(enc.participants[event])
        name = enc.events[event].name
        # components whose state the step depends on beyond their own table (the joint system's
        # manager and the automata its guards read) are always kept
        fixed = getattr(enc, "lift_fixed", frozenset())
        keep = []
        for c, q in state.items():
            if c in fixed:
                keep.append((c, q))
                continue
            if c not in parts:
                if c in want:
                    keep.append((c, q))
                continue
            a = enc.components[c]
            col = a.delta[:, a.event_index(name)]
            if (col < 0).any() or (c in want and (col != want[c]).any()):
                keep.append((c, q))
        return frozenset(keep)

    def _fix_init(self, g: frozenset, cube: frozenset) -> frozenset:
        """Make sure ``g`` (a sub-cube of ``cube``) excludes the initial state (required)."""
        if not self._contains_init(g):
            return g
        for a in sorted(cube):
            if not atom_holds(self.init, a):
                return g | {a}
        raise AssertionError("IC3: cube contains the initial state")  # pragma: no cover

    def _order(self, cube) -> list:
        """The atoms of ``cube``, lowest activity first (IC3ref: drop rarely blocked literals first)."""
        if not self.use_activity:
            return sorted(cube)
        act = self.activity
        return sorted(cube, key=lambda a: (act.get(a, 0.0), a))

    def _bump_cube(self, cube) -> None:
        """Bump the atoms of a learnt cube (IC3ref's ``updateLitOrder``; decay 0.99 per cube)."""
        if not self.use_activity:
            return
        act = self.activity
        for a in cube:
            act[a] = act.get(a, 0.0) + self._bump
        self._bump /= 0.99
        if self._bump > 1e100:  # rescale (same order, no overflow)
            for a in act:
                act[a] *= 1e-100
            self._bump *= 1e-100

    def generalize(self, level: int, cube: frozenset, core: frozenset) -> frozenset:
        """A small sub-cube of ``cube`` whose clause is inductive relative to ``F_{level-1}``."""
        g = self._fix_init(core, cube)
        if self.wide_mic and self.widen_components:
            return self.mic_groups(level - 1, self.widen(level - 1, g), 1)
        g = self.mic(level - 1, g, 1)
        return self.widen(level - 1, g)

    def mic_groups(self, level: int, cube: frozenset, depth: int) -> frozenset:
        """:meth:`mic` over whole components: drop every atom of one component at a time (group dropping).

        For a widened cube (:meth:`widen`) a component has several negative
        atoms; they are dropped together, and the unsat core of each
        successful attempt (and the joins of :meth:`ctg_down`, which keep
        only the atoms a CTG satisfies) widens the remaining sets further.
        """
        act = self.activity
        groups: dict[int, list] = {}
        for a in sorted(cube):
            groups.setdefault(a[0], []).append(a)
        order = sorted(groups, key=lambda c: (min(act.get(a, 0.0) for a in groups[c]), c))
        fails = 0
        i = 0
        while i < len(order) and len(order) > 1 and fails < self.mic_attempts:
            c = order[i]
            head = [a for d in order[:i] for a in groups[d]]
            cand = head + [a for d in order[i + 1:] for a in groups[d]]
            if self._contains_init(cand):
                i += 1
                continue
            ok, got = self.ctg_down(level, cand, len(head), depth)
            if ok:
                keep = set(got)
                order = [d for d in order if d != c]
                for d in order:
                    groups[d] = [a for a in groups[d] if a in keep]
                order = [d for d in order if groups[d]]
                self.stats["mic_drops"] += 1
                fails = 0
            else:
                fails += 1
                i += 1
        return frozenset(a for d in order for a in groups[d])

    def widen(self, level: int, cube: frozenset) -> frozenset:
        """Widen the one-hot groups of ``cube`` (inductive relative to ``F_level``) to sets of states.

        Group widening (heuristic): every positive atom ``(c, q)`` of a
        component in the encoding's ``widen_components`` is replaced by the
        negative atoms "``c`` is not in ``q'``" of every other state ``q'``
        (the same cube under the one-hot validity), and one consecution query
        keeps only the atoms in its unsat core: the component is then "in one
        of the states whose negative atom was dropped" (for the battery
        counter typically an interval, "low <= k").  The result is inductive
        relative to ``F_level``, excludes the initial state and contains the
        input cube; if no value was dropped, the input cube is returned.
        """
        W = self.widen_components
        if not W or not any(c in W and q >= 0 for c, q in cube):
            return cube
        sizes = self.enc.sizes
        wide = set()
        for c, q in cube:
            if c in W and q >= 0:
                wide.update(negated_atom(c, r) for r in range(sizes[c]) if r != q)
            else:
                wide.add((c, q))
        wide = frozenset(wide)
        ok, core = self.consecution(level, wide)
        if not ok:  # pragma: no cover - equivalent to an inductive cube under the one-hot validity
            return cube
        got = self._fix_init(core, wide)
        if not got:  # pragma: no cover - an empty cube would block every state
            return cube
        # fewer values dropped than atoms added back: keep the positive atom (same states, shorter clause)
        out = set()
        for c, q in cube:
            if c in W and q >= 0:
                negs = {a for a in got if a[0] == c}
                if len(negs) >= sizes[c] - 1:
                    out.add((c, q))
                else:
                    out |= negs
                    self.stats["widen_values_dropped"] += sizes[c] - 1 - len(negs)
            elif (c, q) in got:
                out.add((c, q))
        if out == cube:
            return cube
        out = frozenset(out)
        if self._contains_init(out):  # pragma: no cover - got excludes it and out has the same states
            return cube
        self.stats["widened"] += 1
        return out

    def mic(self, level: int, cube: frozenset, depth: int) -> frozenset:
        """Drop atoms of ``cube`` (inductive relative to ``F_level``) while it stays so.

        IC3ref's ``mic``: atoms are tried lowest activity first; each attempt
        is a :meth:`ctg_down`; ``mic_attempts`` failures in a row stop it
        (heuristic).  The result is inductive relative to ``F_level`` as
        strengthened by the CTG clauses learnt on the way.
        """
        g = self._order(cube)
        fails = 0
        i = 0
        while i < len(g) and len(g) > 1 and fails < self.mic_attempts:
            cand = g[:i] + g[i + 1 :]
            if self._contains_init(cand):
                i += 1
                continue
            ok, got = self.ctg_down(level, cand, i, depth)
            if ok:
                keep = set(got)
                g = [a for a in g if a in keep]
                self.stats["mic_drops"] += 1
                fails = 0
            else:
                fails += 1
                i += 1
        return frozenset(g)

    def ctg_down(self, level: int, cube: list, keep_to: int, depth: int) -> tuple[bool, list]:
        """IC3ref's ``ctgDown`` (Hassan, Bradley, Somenzi, FMCAD 2013): make ``cube`` inductive relative to ``F_level``.

        A predecessor ``s`` of the cube in ``F_level`` (a counterexample to
        generalisation) that is itself blocked relative to ``F_{level-1}`` is
        generalised (:meth:`mic`, one recursion level deeper), pushed and
        learnt, at most ``max_ctgs`` times in a row; otherwise the cube is
        *joined* with ``s`` (only the atoms ``s`` agrees with are kept, so
        ``s`` is no longer outside the cube), unless that drops an atom
        before ``keep_to`` (one that already failed to be dropped).  Returns
        ``(True, sub-cube)`` (the core-reduced cube, inductive relative to the
        strengthened ``F_level``, initial state excluded) or ``(False, cube)``.
        """
        ctgs = 0
        while True:
            if self._contains_init(cube):
                return False, cube
            ok, info = self.consecution(level, frozenset(cube))
            if ok:
                core = self._fix_init(info, frozenset(cube))
                return True, [a for a in cube if a in core]
            if depth > self.ctg_depth:
                return False, cube
            ctg = info[0]
            if ctgs < self.max_ctgs and level > 1 and not self._contains_init(ctg):
                ok2, core2 = self.consecution(level - 1, ctg)
                if ok2:
                    ctgs += 1
                    self.stats["ctgs"] += 1
                    g = self._fix_init(core2, ctg)
                    j = level
                    while j < self.k:
                        ok3, _ = self.consecution(j, g)
                        if not ok3:
                            break
                        j += 1
                    g = self.mic(j - 1, g, depth + 1)
                    self.add_cube(g, j)
                    continue
            # join: keep the atoms the CTG agrees with
            ctgs = 0
            state = dict(ctg)
            joined = []
            for idx, (c, q) in enumerate(cube):
                r = state.get(c)
                if (r == q) if q >= 0 else (r is not None and r != ~q):
                    joined.append((c, q))
                elif idx < keep_to:
                    return False, cube
            self.stats["joins"] += 1
            cube = joined

    def add_cube(self, cube: frozenset, level: int) -> None:
        """Block ``cube`` at ``level`` (and so at every level below); bump its atoms' activity."""
        for i in range(1, level + 1):
            fr = self.frames[i]
            # subsumption (heuristic): drop cubes of lower levels containing this one
            if any(cube <= other for other in fr):
                fr[:] = [o for o in fr if not cube <= o]
        self.frames[level].append(cube)
        self._bump_cube(cube)
        cl = self.enc.clause_lits(cube, 0)
        for i in range(1, level + 1):
            self.solvers[i].add_clause(cl)
            self.clauses += 1
        self.stats["learnt"] += 1

    # -- the algorithm -----------------------------------------------------------------

    def block(self, cube: frozenset) -> None:
        """Block the bad cube at the frontier, or raise :class:`_Counterexample`."""
        heap: list = []

        def push(ob):
            heapq.heappush(heap, (ob.level, ob.depth, next(self._counter), ob))
            self.stats["obligations"] += 1

        push(_Obligation(cube, self.k, 0, None, None))
        while heap:
            if self.deadline is not None and time.monotonic() >= self.deadline:
                raise Timeout()
            _, _, _, ob = heapq.heappop(heap)
            if self._contains_init(ob.cube):
                raise _Counterexample(self._chain(ob))
            # already blocked at its level? (cheap syntactic test first)
            if ob.level <= self.k and self._blocked(ob.cube, ob.level):
                continue
            ok, info = self.consecution(ob.level - 1, ob.cube)
            if not ok:
                pred, event = info
                if ob.level - 1 == 0:
                    raise _Counterexample([event] + self._chain(ob))
                if self.lift:
                    pred = self.lift_predecessor(pred, event, ob.cube)
                push(_Obligation(pred, ob.level - 1, ob.depth + 1, ob, event))
                push(ob)
                continue
            g = self.generalize(ob.level, ob.cube, info)
            lv = ob.level
            while lv < self.k:
                ok2, _ = self.consecution(lv, g)
                if not ok2:
                    break
                lv += 1
                self.stats["pushed"] += 1
            self.add_cube(g, lv)
            if lv < self.k:
                push(_Obligation(ob.cube, lv + 1, ob.depth, ob.succ, ob.event))

    def _blocked(self, cube: frozenset, level: int) -> bool:
        if self.widen_components:
            pos = {c: q for c, q in cube if q >= 0}

            def implied(other) -> bool:  # every state of ``cube`` is in ``other``
                for c, q in other:
                    r = pos.get(c)
                    if q >= 0:
                        if r != q:
                            return False
                    elif (r is None or r == ~q) and (c, q) not in cube:
                        return False
                return True
        else:
            def implied(other) -> bool:
                return other <= cube
        for i in range(level, len(self.frames)):
            for other in self.frames[i]:
                if implied(other):
                    return True
        for other in self.lemmas:
            if other <= cube:
                return True
        return False

    def _chain(self, ob: _Obligation) -> list[int]:
        events = []
        while ob is not None and ob.succ is not None:
            events.append(ob.event)
            ob = ob.succ
        return events

    def strengthen(self) -> None:
        """Block every bad state of the frontier frame."""
        enc = self.enc
        s = self.solvers[self.k]
        while True:
            if not self._solve(s, [-self.p0]):
                return
            arr = enc.model_array(s.get_model())
            bad = self.lift_bad(self._state_cube(arr, 0))
            self.block(bad)

    def propagate(self) -> int | None:
        """Push clauses forward; return the level ``i`` with ``F_i = F_{i+1}``, if any."""
        enc = self.enc
        for i in range(1, self.k):
            for cube in list(self.frames[i]):
                if self.deadline is not None and time.monotonic() >= self.deadline:
                    raise Timeout()
                if not self._solve(self.solvers[i], [self.t_act] + enc.cube_lits(sorted(cube), 1)):
                    self.frames[i].remove(cube)
                    self.frames[i + 1].append(cube)
                    self.solvers[i + 1].add_clause(enc.clause_lits(cube, 0))
                    self.clauses += 1
            if not self.frames[i]:
                return i
        return None

    def invariant(self, level: int) -> tuple[frozenset, ...]:
        """The clauses (as cubes) of ``F_level``: the lemmas, then the frames above."""
        learnt = [cb for i in range(level, len(self.frames)) for cb in self.frames[i]]
        return self.lemmas + tuple(sorted(learnt, key=lambda cb: (len(cb), sorted(cb))))

    def check(self) -> tuple[Verdict, object]:
        """Run IC3: ``(PASS, invariant cubes)``, ``(FAIL, events)`` or ``(UNKNOWN, reason)``."""
        if not self.problem.is_good(self.init):
            return Verdict.FAIL, []
        self._new_frame()  # F_0
        self._new_frame()  # F_1
        self.k = 1
        try:
            while True:
                self.strengthen()
                # F_k ⊆ P: frame k is complete; P may be assumed in it (IC3ref does the same)
                self.solvers[self.k].add_clause([self.p0])
                if self.k >= self.max_frames:
                    return Verdict.UNKNOWN, f"frame limit {self.max_frames} reached"
                self._new_frame()
                self.k += 1
                if self.progress is not None:
                    self.progress(Progress("sat:ic3", 0, 0, self.k, 0, time.monotonic() - self._t0, self.clauses))
                level = self.propagate()
                if level is not None:
                    return Verdict.PASS, self.invariant(level + 1)
        except _Counterexample as cex:
            return Verdict.FAIL, cex.events
        except Timeout:
            return Verdict.UNKNOWN, f"timeout at frame {self.k}"


def check_ic3(
    problem: SafetyProblem,
    *,
    lemmas: Lemmas = NO_LEMMAS,
    deadline: float | None = None,
    solver: str = DEFAULT_SOLVER,
    max_frames: int = 200,
    mic_attempts: int = 3,
    max_ctgs: int = 0,
    ctg_depth: int = 1,
    activity: bool = True,
    widen: bool = True,
    progress: Callable[[Progress], None] | None = None,
) -> EngineResult:
    """Prove ``problem.good`` invariant with IC3, or find a counterexample.

    ``mic_attempts``, ``max_ctgs``, ``ctg_depth`` and ``activity`` are the
    generalisation parameters of :class:`IC3`; ``progress`` is called with a
    :class:`~verifier.resources.Progress` (phase ``sat:ic3``, the frame, the
    clauses) whenever a frame is opened.

    Returns
    -------
    EngineResult
        PASS with an ``invariant`` :class:`Proof` (lemmas first, then the
        learnt clauses of the converged frame); FAIL with a run (not
        necessarily shortest); UNKNOWN on timeout or ``max_frames``.
    """
    t0 = time.monotonic()
    ic3 = IC3(
        problem,
        lemmas=lemmas,
        solver=solver,
        deadline=deadline,
        max_frames=max_frames,
        mic_attempts=mic_attempts,
        max_ctgs=max_ctgs,
        ctg_depth=ctg_depth,
        activity=activity,
        widen=widen,
        progress=progress,
    )
    try:
        verdict, info = ic3.check()
        stats = dict(ic3.stats, frames=ic3.k, lemmas=len(ic3.lemmas))
        if verdict is Verdict.PASS:
            proof = Proof("invariant", info, lemmas=len(ic3.lemmas))
            stats["invariant_clauses"] = len(info)
            return EngineResult(
                verdict, "ic3", ic3.k, ic3.clauses, proof=proof, seconds=time.monotonic() - t0, stats=stats
            )
        if verdict is Verdict.FAIL:
            run = problem.encoding.replay(info)
            if problem.is_good(run.states[-1]):  # pragma: no cover - an IC3 bug
                raise AssertionError("IC3: the counterexample does not end in a bad state")
            stats["shortest"] = False
            return EngineResult(verdict, "ic3", ic3.k, ic3.clauses, run=run, seconds=time.monotonic() - t0, stats=stats)
        return EngineResult(verdict, "ic3", ic3.k, ic3.clauses, reason=info, seconds=time.monotonic() - t0, stats=stats)
    finally:
        ic3.close()


def shrink_invariant(
    problem: SafetyProblem,
    cubes: tuple[frozenset, ...],
    *,
    solver: str = DEFAULT_SOLVER,
    deadline: float | None = None,
) -> tuple[frozenset, ...]:
    """A subset of an inductive invariant that is still inductive and implies the property.

    Each clause gets a selector literal.  Starting from the unsat core of
    ``Inv ∧ ¬P``, every kept clause ``C`` adds the core of ``Inv ∧ T ∧ ¬C'``
    (only the time-0 copies are selectable) until nothing new is needed: then
    every kept clause follows from kept clauses by one step, so the kept set
    is inductive (heuristic: cores are not minimal, the result is not a
    minimum).  Returns ``cubes`` unchanged on a deadline.
    """
    enc = problem.encoding
    sel = [enc.pool.id(("shrink-sel", i)) for i in range(len(cubes))]
    index = {v: i for i, v in enumerate(sel)}
    p0, pdefs = enc.formula(problem.good, 0)
    t_act = enc.pool.id(("shrink-T", 0))
    base = enc.constants() + enc.valid(0) + enc.guarded_step(0, t_act) + enc.valid(1) + pdefs
    with Solver(name=solver, bootstrap_with=base) as s:
        for v, cb in zip(sel, cubes):
            s.add_clause([-v] + enc.clause_lits(cb, 0))
        if solve_until(s, [-p0], deadline) is False:  # the property alone is valid: nothing needed
            return ()
        r = solve_until(s, sel + [-p0], deadline)
        if r is None or r:
            return cubes
        keep = {index[v] for v in s.get_core() if v in index}
        work = list(keep)
        while work:
            i = work.pop()
            r = solve_until(s, sel + [t_act] + enc.cube_lits(sorted(cubes[i]), 1), deadline)
            if r is None or r:  # deadline, or not inductive (cannot happen for an invariant)
                return cubes
            for v in s.get_core():
                j = index.get(v)
                if j is not None and j not in keep:
                    keep.add(j)
                    work.append(j)
    return tuple(cubes[i] for i in sorted(keep))
