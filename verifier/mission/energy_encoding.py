"""The SAT encoding of the joint system with the battery and the replanner (issue 16).

Design note
-----------
Idea
    :mod:`verifier.mission.replan` explores the joint system ``(c, k, m, w, a,
    b)`` -- closed-loop state, plan variant, manager state of the variant,
    whereabouts, battery interval counter -- breadth first.  This module writes
    the same transition relation as clauses, so that the SAT engine
    (:mod:`verifier.sat`: BMC, k-induction, IC3) decides the safety kinds
    ``energy-safe`` and ``mission-invariant`` with a battery without
    enumerating the product.  It builds on
    :class:`verifier.mission.joint_encoding.JointEncoding` (closed loop,
    manager ``select`` / ``next`` with guard-class DNFs) and adds:

    * one *union manager*: the states of every plan variant's compiled
      manager, ``(k, mode, stage, pos, task, goal)``, as one one-hot component
      ``manager`` (the variants share the closed loop and the policy, hence the
      guard atoms and classes; this is checked);
    * three one-hot components ``whereabouts`` (the codes of
      :class:`~verifier.mission.replan.Whereabouts`), ``battery.low`` and
      ``battery.high`` (levels ``-1`` = exhausted, ``0 .. L``);
    * the nondeterminism of the explicit search made visible as *events*: for
      a closed-loop event ``e`` that may charge energy, ``e#dead`` is the
      successor with an exhausted battery; for an event that may end a phase,
      ``e#run<i>`` is the replanner's ``i``-th group of gauge readings (a
      maximal run of levels with the same decision, the groups of
      :func:`verifier.mission.replan._replans`).  Plain ``e`` is the alive
      successor without a replan.  Each extra event moves the automata exactly
      as ``e`` (its columns are copies), so the product machinery, IC3's
      structural lifting and the replay of a run from its events work
      unchanged, and every step is deterministic given its event.

Which counter, and why one-hot
    The battery bounds are one-hot (``L + 2`` atoms each), not binary.  The
    engine's IC3 works on atoms ``(component, state)`` (cubes, generalisation,
    lifting, certificates): a one-hot counter is two more components, a
    binary one would need cubes over bit literals, which the engine does not
    have.  The charges are table look-ups, not arithmetic: per step a drop
    ``d`` (one-hot over the few distinct drops of the tables) and the level
    ``l`` give ``l - d`` by one clause per (drop, level) pair, and a replan
    clips the interval to a group's bounds (``max`` / ``min`` with constants)
    by one clause per (group, level); with a binary counter each would be a
    subtractor or comparator circuit over ``log2 L`` bits.  The counter's range
    is small (``L`` = the initial level + 1: 25 at resolution 0.25 for
    fig6_3's 6 units, 59 for chapter 7's 14.7), so the one-hot cost is a few
    hundred variables per step.  ``docs/benchmarks.md`` has the figures.

The clauses of one step (beside :meth:`JointEncoding.step`)
    ``D+[d]``, ``D-[d]`` (one-hot): the greatest and least level drop of the
    step, and ``w'`` the new whereabouts, read from the tables
    ``Variant.dmax``, ``dmin``, ``dw`` of :mod:`verifier.mission.replan`
    (the explicit engine's own tables, so verdicts can be equal), per
    (manager state, event) -- rows with equal whereabouts columns share a
    group variable, so a fault event costs one clause per (row group,
    whereabouts), not per manager state.  ``A[l]`` / ``Aneg``: the lower bound
    after the drop (clamped at 0) / it is below 0; ``B[l]`` / ``Bneg`` the
    same for the upper bound.  ``e#dead`` needs ``Aneg`` and leads to
    ``low = high = -1``; every other event needs ``not Bneg``; plain events
    copy ``A``, ``B``; ``e#run<i>`` needs the phase end, the group to meet
    ``[A, min(B, L - 1)]`` and the target manager state in the plan mode, and
    sets ``low = max(A, first level)``, ``high = min(B, last level + 1)``;
    plain ``e`` at a phase end whose target is in the plan mode is forbidden
    (the replanner acts).  An exhausted battery has no successors.  With the
    battery monitor: ``LW`` (low below the warning level of the variant and
    whereabouts) and ``G_btr = N`` and ``wrn_btr`` enabled force the step to
    be ``wrn_btr``; ``ctr_btr`` needs the low bound below the critical level.

Semantics, exactly
    :meth:`EnergyEncoding.successor` is the explicit semantics of one joint
    step on the same tables (used to replay every decoded run; a mismatch
    with the solver's states is an encoding bug).  The relation equals
    :func:`verifier.mission.replan.explore_replan`'s: the tests compare the
    reachable states of both on small missions (``tests/mission/
    test_energy_encoding.py``).  The variants are the closure of the initial
    one under every decision at every level (:func:`close_variants`), which
    may compile a few variants the search never reaches; their states are
    unreachable and cost only clauses.

Limitations
    ``replan-feasible``, ``mission-nonblocking`` and ``nominal-completion``
    ask for paths from every reachable state (fixpoints): they are not
    safety properties and stay with the explicit engine.  ``no-stall`` with
    a battery is not encoded yet (``mission-reachable`` is: its goal negated is
    the invariant, with ``allowed`` the nominal events).  A phase end
    whose manager state has no counterpart in the new variant is an error
    when the encoding is built (the explicit search fails only if it
    reaches it).  The closure of the variants compiles every plan the
    replanner could choose at any level, which for long missions may be more
    than the search reaches.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from ..errors import MissionError
from ..model.automaton import Automaton, ComponentKind, Event
from ..sat.encoding import Encoding
from ..sat.formula import Formula, ast_formula, f_and, f_in, f_not, f_or
from ..sat.problem import PropertyKind
from .energy import EXHAUSTED
from .joint_encoding import JointEncoding, JointProblem
from .predicates import JointPredicate
from .replan import ReplanSystem, Whereabouts

__all__ = [
    "DEAD",
    "RUN",
    "EnergyEncoding",
    "battery_predicate_formula",
    "close_variants",
    "energy_safe_formula",
    "make_energy_problem",
    "need_levels",
]

#: Suffix of the event that exhausts the battery.
DEAD = "#dead"
#: Prefix of the suffix of a replanner group event (``e#run0``, ``e#run1``, ...).
RUN = "#run"


def close_variants(system: ReplanSystem) -> list[int]:
    """Compile every variant the replanner can choose, from the initial one, at any level; their indices."""
    if not system.replanning:
        return [system.initial]
    seen = [system.initial]
    todo = [system.initial]
    while todo:
        k = todo.pop()
        v = system.variants[k]
        for ph in v.order:
            for order in system.decisions(k, ph):
                kn = system.variant(order)
                if kn not in seen:
                    seen.append(kn)
                    todo.append(kn)
    return sorted(seen)


def need_levels(system: ReplanSystem, v) -> tuple[np.ndarray, np.ndarray]:
    """Per whereabouts of variant ``v``: the energy need (upper figure home + reserve) and the least safe level.

    The table of ``energy-safe`` (both engines): a state before a goal is unsafe when its lower bound is below it.
    """
    e = system.energy
    need = np.array([e.bounds(system.return_energy(v, w))[1] if _valid_w(system, v, w) else 0.0
                     for w in range(system.n_w_bound)]) + e.consumption.reserve
    return need, np.maximum(0, np.ceil(need / e.resolution - 1e-9)).astype(np.int64)


def _valid_w(system, v, w) -> bool:
    return w == Whereabouts.LAUNCH or w == system.home() or (w - 1) // 2 < len(v.tasks)


def _runs(orders: Sequence[tuple]) -> list[tuple[int, int, tuple]]:
    """Maximal runs of consecutive levels with the same decision: ``(first, last, order)``."""
    out: list[list] = []
    for lev, o in enumerate(orders):
        if out and out[-1][2] == o:
            out[-1][1] = lev
        else:
            out.append([lev, lev, o])
    return [tuple(r) for r in out]


@dataclass
class _Row:
    """A (union manager state, closed-loop event) where a phase ends: its decision groups."""

    km: int
    base: int
    runs: list  # (first level, last level, target variant)


class _UnionManager:
    """Every variant's compiled manager as one table over the augmented events (duck type of ``Manager``)."""

    def __init__(self, system: ReplanSystem, ks: Sequence[int], n_aug: int):
        vs = [system.variants[k] for k in ks]
        m0 = vs[0].manager
        for v in vs[1:]:
            mg = v.manager
            if (mg.atoms != m0.atoms or mg.class_bits.shape != m0.class_bits.shape
                    or not np.array_equal(mg.class_bits, m0.class_bits) or not np.array_equal(mg.cls, m0.cls)):
                raise MissionError(f"plan variants {vs[0].label()} and {v.label()} have different guard classes: "
                                   "the SAT encoding needs one set", element="energy")
        self.system = system
        self.variant_ids = list(ks)
        self.offset = {}
        off = 0
        for k, v in zip(ks, vs):
            self.offset[k] = off
            off += v.manager.n_states
        self.n_states = off
        self.atoms = m0.atoms
        self.class_bits = m0.class_bits
        self.cls = m0.cls
        self.n_classes = m0.n_classes
        self.variant_of = np.concatenate([np.full(v.manager.n_states, k, dtype=np.int64) for k, v in zip(ks, vs)])
        self.local = np.concatenate([np.arange(v.manager.n_states, dtype=np.int64) for v in vs])
        self.states = [(','.join(str(p) for p in v.order) or 'home',) + tuple(st) for v in vs for st in v.manager.states]
        self.is_goal = np.concatenate([v.manager.is_goal for v in vs])
        self.follows = np.concatenate([v.follows for v in vs])
        E = len(system.cl.events)
        G = self.class_bits.shape[0]
        self.select = np.zeros((self.n_states, n_aug, G), dtype=bool)
        self.next = np.zeros((self.n_states, n_aug, G), dtype=np.int32)
        for k, v in zip(ks, vs):
            o = self.offset[k]
            M = v.manager.n_states
            self.select[o:o + M, :E] = v.manager.select
            self.next[o:o + M, :E] = v.manager.next + o

    def km(self, k: int, m: int) -> int:
        return self.offset[k] + int(m)

    def variables_of(self, km: int) -> dict:
        v = self.system.variants[int(self.variant_of[km])]
        return v.manager.variables_of(int(self.local[km]))


class EnergyEncoding(JointEncoding):
    """The joint system with battery and replanning as clauses (see the module docstring).

    Parameters
    ----------
    system : ReplanSystem
        Its variants are closed (:func:`close_variants`) first.
    allowed : sequence of bool, optional
        Per closed-loop event: may it occur (``via = "nominal"``).

    Attributes
    ----------
    base : numpy.ndarray
        Per augmented event (closed-loop order, then the ``#dead`` and ``#run``
        events): its closed-loop event.
    kind : list of str
        Per augmented event: ``plain``, ``dead`` or ``run``; ``run_index`` the group.
    w_comp, low_comp, high_comp : int
        Component indices of the whereabouts and the battery bounds.
    """

    def __init__(self, system: ReplanSystem, allowed: Sequence[bool] | None = None):
        self.system = system
        cl = system.cl
        self.ks = close_variants(system)
        vs = [system.variants[k] for k in self.ks]
        E = len(cl.events)
        L = system.levels
        self.L = L
        self.H = max(system.energy.initial_bounds[1], L - 1)
        charging = sorted({int(j) for v in vs for j in np.flatnonzero((v.dmax > 0).any(axis=(0, 2)))})
        ending = sorted({int(j) for v in vs for j in np.flatnonzero((v.phase_end >= 0).any(axis=0))}) \
            if system.replanning else []
        # the replanner's groups per (variant, phase)
        groups: dict[tuple, list] = {}
        for k, v in zip(self.ks, vs):
            for ph in v.order:
                if system.replanning:
                    groups[(k, ph)] = [(a, b, system.variant(o)) for a, b, o in _runs(system.decisions(k, ph))]
        n_runs = max((len(g) for g in groups.values()), default=0)
        base = list(range(E))
        kind = ["plain"] * E
        run_index = [-1] * E
        names = list(cl.event_names)
        events = list(cl.events)
        for j in charging:
            base.append(j), kind.append("dead"), run_index.append(-1)
            names.append(cl.event_names[j] + DEAD)
            events.append(Event(names[-1], cl.events[j].kind, cl.events[j].observable))
        for j in ending:
            for i in range(n_runs):
                base.append(j), kind.append("run"), run_index.append(i)
                names.append(f"{cl.event_names[j]}{RUN}{i}")
                events.append(Event(names[-1], cl.events[j].kind, cl.events[j].observable))
        self.base = np.array(base, dtype=np.int64)
        self.kind = kind
        self.run_index = run_index
        EA = len(events)
        mgr = _UnionManager(system, self.ks, EA)
        self.union = mgr
        # extra columns of the union tables
        for ja in range(E, EA):
            b = base[ja]
            mgr.select[:, ja] = mgr.select[:, b]
            mgr.next[:, ja] = mgr.next[:, b]
        # augmented automata: copies of the base columns
        comps = []
        for a in cl.components:
            extra = [ja for ja in range(E, EA) if a.has_event(cl.event_names[base[ja]])]
            if not extra:
                comps.append(a)
                continue
            cols = [a.delta[:, a.event_index(cl.event_names[base[ja]])] for ja in extra]
            comps.append(Automaton(a.name, a.kind, tuple(a.events) + tuple(events[ja] for ja in extra), a.states,
                                   a.initial, np.column_stack([a.delta] + cols), a.marked, validate=False))
        self.n_cl = len(comps)
        W = system.n_w_bound
        levels = ("exhausted",) + tuple(str(x) for x in range(self.H + 1))
        a0, b0 = system.energy.initial_bounds
        for name, states, init in (("whereabouts", tuple(f"w{w}" for w in range(W)), Whereabouts.LAUNCH),
                                   ("battery.low", levels, a0 + 1), ("battery.high", levels, b0 + 1)):
            comps.append(Automaton(name, ComponentKind.SUPERVISOR, tuple(events), states, init,
                                   np.full((len(states), EA), -1, dtype=np.int32), np.ones(len(states), bool),
                                   validate=False))
        self.w_comp, self.low_comp, self.high_comp = self.n_cl, self.n_cl + 1, self.n_cl + 2
        aug_allowed = None
        if allowed is not None:
            aug_allowed = np.asarray(allowed, dtype=bool)[self.base]
        aug_cl = SimpleNamespace(components=tuple(comps), events=tuple(events), n_plants=cl.n_plants,
                                 event_names=tuple(names))
        # the replan rows: (km, base) -> groups, and the run events' targets in the union tables
        self.rows: dict[tuple[int, int], _Row] = {}
        for k, v in zip(self.ks, vs):
            for m, j in zip(*np.nonzero(v.phase_end >= 0)):
                if not system.replanning:
                    break
                km = mgr.km(k, m)
                if mgr.is_goal[km]:
                    continue
                self.rows[(km, int(j))] = _Row(km, int(j), groups[(k, int(v.phase_end[m, j]))])
        self._run_event = {(int(b), i): ja for ja, (b, kd, i) in enumerate(zip(base, kind, run_index)) if kd == "run"}
        for (km, j), row in self.rows.items():
            k = int(mgr.variant_of[km])
            v = system.variants[k]
            for i, (_a, _b, kn) in enumerate(row.runs):
                ja = self._run_event[(j, i)]
                vn = system.variants[kn]
                for g in range(mgr.class_bits.shape[0]):
                    m2 = int(mgr.local[mgr.next[km, j, g]])
                    if not v.follows[m2] or kn == k:
                        continue  # no replan there (forbidden by a clause), or the same plan
                    st = v.manager.states[m2]
                    mn = vn.sid.get(st)
                    if mn is None:
                        raise MissionError(f"replanning to {vn.label()}: manager state {st} of {v.label()} "
                                           "has no counterpart (plans differ before the phase end)")
                    mgr.next[km, ja, g] = mgr.km(kn, mn)
        # union tables of the energy
        self.dmax = np.concatenate([v.dmax for v in vs]).astype(np.int64)
        self.dmin = np.concatenate([v.dmin for v in vs]).astype(np.int64)
        self.dw = np.concatenate([v.dw for v in vs]).astype(np.int64)
        self.energy = np.concatenate([v.energy for v in vs])
        super().__init__(aug_cl, mgr, aug_allowed)
        self.cl = cl
        self.aug_cl = aug_cl
        mine = {self.w_comp, self.low_comp, self.high_comp}
        self._defined = [c for c in self._defined if c[0] not in mine]
        self._undefined = [c for c in self._undefined if c[0] not in mine]
        blocked = set()
        for c in range(self.n_cl):
            a = self.components[c]
            for j, jl in self._alpha[c]:
                if not (a.delta[:, jl] >= 0).any():
                    blocked.add(j)
        self._blocked = sorted(blocked)
        # encoding event index -> augmented event index
        aug_index = {n: i for i, n in enumerate(names)}
        self._to_aug = np.array([aug_index[e.name] for e in self.events], dtype=np.int64)
        self._enc_of_aug = np.empty(EA, dtype=np.int64)
        self._enc_of_aug[self._to_aug] = np.arange(len(self.events))
        fixed = set(self.lift_fixed) | mine
        self.monitor = system.monitor
        if system.monitor:
            fixed.add(system.btr_component)
            we = cl.event_names[system.warn_event]
            fixed |= {c for c in range(self.n_cl) if self.components[c].has_event(we)}
            self.warn = {k: system.variants[k].warn for k in self.ks}
            self.critical = {k: system.variants[k].critical for k in self.ks}
        self.lift_fixed = frozenset(fixed)
        #: components whose atoms IC3 widens to sets of states in learnt cubes (verifier.sat.ic3.IC3.widen)
        self.widen_components = frozenset({self.mgr, self.w_comp, self.low_comp, self.high_comp})
        self._prepare_energy()

    # -- variables ---------------------------------------------------------------------------

    def lo(self, level: int, t: int) -> int:
        return self.x(self.low_comp, level + 1, t)

    def hi(self, level: int, t: int) -> int:
        return self.x(self.high_comp, level + 1, t)

    def xw(self, w: int, t: int) -> int:
        return self.x(self.w_comp, w, t)

    def xm(self, km: int, t: int) -> int:
        return self.x(self.mgr, km, t)

    def aux(self, what, t: int) -> int:
        return self.pool.id((("energy",) + tuple(what) if isinstance(what, tuple) else ("energy", what), t))

    def _events_of(self, b: int) -> list[int]:
        """Encoding indices of the augmented events whose base is closed-loop event ``b``."""
        return [int(self._enc_of_aug[ja]) for ja in np.flatnonzero(self.base == b)]

    # -- compiled tables -----------------------------------------------------------------------

    def _prepare_energy(self) -> None:
        """Group the table rows (compiled once, instantiated per step)."""
        E = len(self.cl.events)
        self.dp_vals = sorted(set(np.unique(self.dmax).tolist()) | {0})
        self.dm_vals = sorted(set(np.unique(self.dmin).tolist()) | {0})
        # per table: list of (base event, kind, payload)
        self._tab = {}
        for name, tab in (("dp", self.dmax), ("dm", self.dmin), ("w", self.dw)):
            rows = []
            for b in range(E):
                T = tab[:, b, :]
                evs = self._events_of(b)
                if name == "w" and (T == np.arange(T.shape[1])).all():
                    rows.append((evs, "identity", None))
                    continue
                if (T == T[0, 0]).all():
                    rows.append((evs, "const", int(T[0, 0])))
                    continue
                uniq, inv = np.unique(T, axis=0, return_inverse=True)
                inv = inv.reshape(-1)
                for g in range(uniq.shape[0]):
                    kms = np.flatnonzero(inv == g).tolist()
                    rows.append((evs, "group", (b, g, kms, uniq[g].tolist())))
            self._tab[name] = rows

    def _table_clauses(self, name: str, target, t: int) -> list[list[int]]:
        out = []
        for evs, how, data in self._tab[name]:
            if how == "const":
                for j in evs:
                    out.append([-self.e(j, t), target(data)])
            elif how == "identity":
                for w in range(self.sizes[self.w_comp]):
                    for j in evs:
                        out.append([-self.e(j, t), -self.xw(w, t), target(w)])
            else:
                b, g, kms, row = data
                const = all(x == row[0] for x in row)
                if len(kms) == 1:
                    head = [-self.xm(kms[0], t)]
                else:
                    gv = self.aux((name, b, g), t)
                    out.extend([-self.xm(km, t), gv] for km in kms)
                    head = [-gv]
                for j in evs:
                    if const:
                        out.append(head + [-self.e(j, t), target(row[0])])
                    else:
                        for w, val in enumerate(row):
                            out.append(head + [-self.e(j, t), -self.xw(w, t), target(val)])
        return out

    def step(self, t: int) -> list[list[int]]:
        """The joint transition relation with the battery and the replanner (see the module docstring)."""
        out = super().step(t)
        e, lo, hi, xm = self.e, self.lo, self.hi, self.xm
        H = self.H
        dp = {d: self.aux(("dp", d), t) for d in self.dp_vals}
        dm = {d: self.aux(("dm", d), t) for d in self.dm_vals}
        out += self._exactly_one(list(dp.values())) + self._exactly_one(list(dm.values()))
        out += self._table_clauses("dp", lambda d: dp[d], t)
        out += self._table_clauses("dm", lambda d: dm[d], t)
        out += self._table_clauses("w", lambda w: self.xw(w, t + 1), t)
        A = [self.aux(("A", x), t) for x in range(H + 1)]
        B = [self.aux(("B", x), t) for x in range(H + 1)]
        aneg, bneg = self.aux("Aneg", t), self.aux("Bneg", t)
        out.append([-lo(EXHAUSTED, t)])  # a dead battery has no successors
        out.append([-hi(EXHAUSTED, t)])
        for d in self.dp_vals:
            for x in range(H + 1):
                y = x - d
                out.append([-dp[d], -lo(x, t), A[max(y, 0)]])
                out.append([-dp[d], -lo(x, t), aneg if y < 0 else -aneg])
        for d in self.dm_vals:
            for x in range(H + 1):
                y = x - d
                if y >= 0:
                    out.append([-dm[d], -hi(x, t), B[y]])
                    out.append([-dm[d], -hi(x, t), -bneg])
                else:
                    out.append([-dm[d], -hi(x, t), bneg])
        plain = self.aux("plain", t)
        F1 = self.aux("follows", t + 1)
        fol = np.flatnonzero(self.union.follows).tolist()
        out.append([-F1] + [xm(km, t + 1) for km in fol])
        out.extend([-xm(km, t + 1), F1] for km in fol)
        for j in range(len(self.events)):
            ja = int(self._to_aug[j])
            kd = self.kind[ja]
            if kd == "dead":
                out.append([-e(j, t), aneg])
                out.append([-e(j, t), lo(EXHAUSTED, t + 1)])
                out.append([-e(j, t), hi(EXHAUSTED, t + 1)])
                continue
            out.append([-e(j, t), -bneg])
            if kd == "plain":
                out.append([-e(j, t), plain])
        for x in range(H + 1):
            out.append([-plain, -A[x], lo(x, t + 1)])
            out.append([-plain, -B[x], hi(x, t + 1)])
        # the replanner
        run_ok: dict[int, list[int]] = {}
        for (km, b), row in self.rows.items():
            jp = int(self._enc_of_aug[b])
            out.append([-xm(km, t), -e(jp, t), -F1])  # in the plan mode after a phase end: the replanner acts
            for i, (first, last, _kn) in enumerate(row.runs):
                j = int(self._enc_of_aug[self._run_event[(b, i)]])
                run_ok.setdefault(j, []).append(km)
                h = [-xm(km, t), -e(j, t)]
                out.extend(h + [-B[x]] for x in range(min(first, H + 1)))
                out.extend(h + [-A[x]] for x in range(last + 1, H + 1))
                out.extend(h + [-A[x], lo(max(x, first), t + 1)] for x in range(H + 1))
                out.extend(h + [-B[x], hi(min(x, last + 1), t + 1)] for x in range(H + 1))
        for j in range(len(self.events)):
            ja = int(self._to_aug[j])
            if self.kind[ja] == "run":
                out.append([-e(j, t), F1])
                out.append([-e(j, t)] + [xm(km, t) for km in run_ok.get(j, [])])
        if self.monitor:
            out += self._monitor_clauses(t)
        return out

    def _variant_lits(self, t: int) -> tuple[dict, list]:
        """``V_k(t)``: the manager is in variant ``k`` (exact: both directions)."""
        mgr = self.union
        V = {k: self.aux(("V", k), t) for k in self.ks}
        out = []
        for k in self.ks:
            kms = np.flatnonzero(mgr.variant_of == k).tolist()
            out.append([-V[k]] + [self.xm(km, t) for km in kms])
            out.extend([-self.xm(km, t), V[k]] for km in kms)
        return V, out

    def _monitor_clauses(self, t: int) -> list[list[int]]:
        system, cl = self.system, self.cl
        V, out = self._variant_lits(t)
        LW, LC = self.aux("LW", t), self.aux("LC", t)
        for k in self.ks:
            for w in range(self.sizes[self.w_comp]):
                thr = int(self.warn[k][w])
                below = [self.lo(x, t) for x in range(min(thr, self.H + 1))]
                above = [self.lo(x, t) for x in range(max(thr, 0), self.H + 1)]
                out.append([-V[k], -self.xw(w, t), -LW] + below)
                out.append([-V[k], -self.xw(w, t), LW] + above)
                crit = int(self.critical[k][w])
                out.append([-V[k], -self.xw(w, t), -LC] + [self.lo(x, t) for x in range(min(crit, self.H + 1))])
        we = cl.event_names[system.warn_event]
        en = self.aux("wrn-enabled", t)
        dis = []
        for c in range(self.n_cl):
            a = self.components[c]
            if not a.has_event(we):
                continue
            col = a.delta[:, a.event_index(we)]
            out.append([-en] + [self.x(c, q, t) for q in np.flatnonzero(col >= 0).tolist()])
            dis += [self.x(c, q, t) for q in np.flatnonzero(col < 0).tolist()]
        out.append([en] + dis)
        forced = [-LW, -self.x(system.btr_component, system.btr_nominal, t), -en]
        out.append(forced + [self.e(j, t) for j in self._events_of(system.warn_event)])
        if system.critical_event is not None:
            for j in self._events_of(system.critical_event):
                out.append([-self.e(j, t), LC])
        return out

    # -- explicit semantics ----------------------------------------------------------------------

    def initial_state(self) -> tuple[int, ...]:
        return tuple(a.initial for a in self.components)

    def successor(self, state: Sequence[int], j: int) -> tuple[int, ...] | None:
        """The joint successor of ``state`` by encoding event ``j`` on the tables (None: no such step)."""
        system, mgr, cl = self.system, self.union, self.cl
        km = int(state[self.mgr])
        low, high = int(state[self.low_comp]) - 1, int(state[self.high_comp]) - 1
        if mgr.is_goal[km] or low == EXHAUSTED or high == EXHAUSTED or not self.allowed[j]:
            return None
        ja = int(self._to_aug[j])
        b, kd = int(self.base[ja]), self.kind[ja]
        out = list(state)
        name = self.events[j].name
        for c in self.participants[j]:
            if c >= self.n_cl:
                continue
            tq = self.components[c].step(int(state[c]), name)
            if tq is None:
                return None
            out[c] = tq
        g0, g1 = self.guard_class(state), self.guard_class(out)
        if g0 is None or g1 is None:
            return None
        if self.events[j].controllable and not mgr.select[km, ja, g0]:
            return None
        w = int(state[self.w_comp])
        k = int(mgr.variant_of[km])
        if self.monitor:
            forced = (low < self.warn[k][w] and int(state[system.btr_component]) == system.btr_nominal
                      and all(self.components[c].step(int(state[c]), cl.event_names[system.warn_event]) is not None
                              for c in range(self.n_cl)
                              if self.components[c].has_event(cl.event_names[system.warn_event])))
            if forced and b != system.warn_event:
                return None
            if b == system.critical_event and not low < self.critical[k][w]:
                return None
        m2 = int(mgr.next[km, b, g1])
        a2 = low - int(self.dmax[km, b, w])
        b2 = high - int(self.dmin[km, b, w])
        out[self.w_comp] = int(self.dw[km, b, w])
        if kd == "dead":
            if a2 >= 0:
                return None
            out[self.mgr] = m2
            out[self.low_comp] = out[self.high_comp] = 0
            return tuple(out)
        if b2 < 0:
            return None
        a2 = max(a2, 0)
        row = self.rows.get((km, b))
        replan = row is not None and bool(mgr.follows[m2])
        if kd == "plain":
            if replan:
                return None
            out[self.mgr] = m2
            out[self.low_comp], out[self.high_comp] = a2 + 1, b2 + 1
            return tuple(out)
        i = self.run_index[ja]
        if not replan or i >= len(row.runs):
            return None
        first, last, _kn = row.runs[i]
        if first > b2 or last < a2:
            return None
        out[self.mgr] = int(mgr.next[km, ja, g1])
        out[self.low_comp], out[self.high_comp] = max(a2, first) + 1, min(b2, last + 1) + 1
        return tuple(out)

    def decode_state(self, state: Sequence[int]) -> dict:
        """``k``, ``m`` (the variant's manager state), ``w``, ``a``, ``b`` of an encoding state."""
        km = int(state[self.mgr])
        return {"k": int(self.union.variant_of[km]), "m": int(self.union.local[km]), "w": int(state[self.w_comp]),
                "a": int(state[self.low_comp]) - 1, "b": int(state[self.high_comp]) - 1}

    def closed_loop_event(self, j: int) -> int:
        return int(self.base[int(self._to_aug[j])])

    def event_kind(self, j: int) -> str:
        return self.kind[int(self._to_aug[j])]

    def describe(self) -> dict:
        d = super().describe()
        d["battery"] = ("one-hot components 'whereabouts', 'battery.low', 'battery.high' (state 'exhausted' = -1, "
                        "then the levels); manager = every plan variant's compiled manager (k|mode|stage|pos|task|goal); "
                        "events e#dead (the battery exhausted) and e#run<i> (the replanner's i-th group of gauge "
                        "readings) move the automata as e")
        return d

    def energy_sizes(self) -> dict:
        return {"variants": len(self.ks), "levels": self.L, "union_manager_states": self.union.n_states,
                "augmented_events": len(self.events), "whereabouts": self.sizes[self.w_comp],
                "replan_rows": len(self.rows)}


# ====================================================================== properties


def energy_safe_formula(enc: EnergyEncoding, deficit: int = 0) -> Formula:
    """"Energy-safe": not exhausted, and before a goal the low bound is at least the safe level of (variant, whereabouts).

    ``deficit > 0``: the weaker property "the low bound is at least the safe level minus ``deficit``" (its
    failures are failures of the property, with a deeper shortfall: the SAT runner looks for those when the
    shallow ones are artefacts of the rounding).
    """
    mgr, system = enc.union, enc.system
    n_m = mgr.n_states
    bad = [f_in(enc.low_comp, [0], enc.sizes[enc.low_comp])]
    for k in enc.ks:
        v = system.variants[k]
        _need, safe = need_levels(system, v)
        kms = np.flatnonzero((mgr.variant_of == k) & ~mgr.is_goal)
        if not kms.size:
            continue
        here = f_in(enc.mgr, kms, n_m)
        by_safe: dict[int, list[int]] = {}
        for w in range(enc.sizes[enc.w_comp]):
            by_safe.setdefault(int(safe[w]), []).append(w)
        for s, ws in by_safe.items():
            s -= deficit
            if s <= 0:
                continue
            low = f_in(enc.low_comp, [x + 1 for x in range(min(s, enc.H + 1))], enc.sizes[enc.low_comp])
            bad.append(f_and([here, f_in(enc.w_comp, ws, enc.sizes[enc.w_comp]), low]))
    return f_not(f_or(bad))


def battery_predicate_formula(enc: EnergyEncoding, text: str) -> Formula:
    """A joint predicate in every variant (its manager variables read in the variant's own manager).

    Raises
    ------
    ModelError
        The predicate does not bind in some variant.
    """
    mgr, system = enc.union, enc.system
    n_m = mgr.n_states
    cases = []
    for k in enc.ks:
        v = system.variants[k]
        pred = JointPredicate(text, system.cl, v.manager)
        kms = np.flatnonzero(mgr.variant_of == k)
        variables = {int(km): v.manager.variables_of(int(mgr.local[km])) for km in kms}

        def leaf(node, pred=pred, variables=variables, kms=kms):
            if node[0] == "var":
                _, name, vals, neg = node
                return f_in(enc.mgr, [km for km in kms.tolist() if (variables[km][name] in vals) != neg], n_m)
            _, a, neg = node
            ci, vals = pred.atoms[a]
            comp = enc.components[ci]
            qs = np.flatnonzero(comp.marked).tolist() if vals is None else sorted(vals)
            f = f_in(ci, qs, comp.n_states)
            return f_not(f) if neg else f

        cases.append(f_and([f_in(enc.mgr, kms, n_m), ast_formula(pred.ast, leaf)]))
    return f_or(cases)


def make_energy_problem(enc: EnergyEncoding, good: Formula) -> JointProblem:
    """The problem "``good`` holds in every reachable joint state"; lemmas from the closed loop's automata alone."""
    sub = Encoding(enc.cl.components)
    return JointProblem(PropertyKind.INVARIANT, enc, good, enc.n_plants, None, lemma_encoding=sub)
