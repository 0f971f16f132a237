"""Reference replay of traces with the battery and the replanner (issue 16).

Design note
-----------
Idea
    The checks of :mod:`verifier.checks.mission_replan` run on the joint system
    of :mod:`verifier.mission.replan`: numpy tables of energy drops, whereabouts
    codes and precomputed replanner decisions per plan variant.  This module
    replays their counterexamples *independently* of those tables, in the
    style of :mod:`verifier.mission.simulator`: one
    :class:`~verifier.mission.simulator.Simulator` per plan (plants,
    supervisors, the policy interpreted from its text), and, on top of it, its
    own bookkeeping of what the battery abstraction adds:

    * the vehicle's *whereabouts* as plain values (Launch, on the leg of task
      ``t``, at its end, flying home), moved by the plan's events and the
      faults;
    * the battery's interval counter ``[a, b]`` of :mod:`verifier.mission.energy`
      (the same documented semantics, computed here from the consumption
      model, not from the checker's tables): an event of predicted energy
      ``e`` consumes any value in ``[e (1 - tol), e (1 + tol)]`` and moves the
      counter by ``a -= ceil(hi / r)``, ``b -= floor(lo / r)``; a battery that
      may be exhausted (``a < 0``) splits into a dead state and a live one
      with ``a = 0`` (when ``b >= 0``);
    * the replanner: at the end of a phase, when the manager stays in the plan
      mode, the planner (:func:`verifier.mission.planner.replan`, the same
      function as ``verifier plan --battery --from P.end``, independent of the
      joint search) is asked for every gauge reading in ``[a, b]``;
      consecutive readings with the same answer form one successor, its
      battery tightened to the cells read;
    * the battery monitor (``monitor``): ``wrn_btr`` forced while the lower
      bound is under the way home + reserve + the largest leg (+ one level),
      ``ctr_btr`` only under the way home + reserve;
    * the exact charge: along the replayed trace, the real charges of every
      choice of consumptions inside the tolerance are propagated as an
      interval (intersected with the counter at every step); an empty
      interval refutes the trace.

    :meth:`EnergySimulator.confirm` replays a trace step by step: every event
    must be possible (plants, supervisors, the simulator's own priority
    evaluation, the monitor), and every recorded automaton state, mode, plan,
    battery interval and whereabouts must be one of the simulator's successors.
    Then it confirms the claim at the end with its own search over the same
    semantics: ``energy-unsafe`` (the exact lower charge below the way home
    from the farthest point, upper figure, plus the reserve, or an exhausted
    battery), ``infeasible-plan`` (no end of the plan reachable with manager
    and allowed events without a change of plan), ``blocking`` and
    ``unreachable`` (no goal reachable), ``invariant`` (the predicate false),
    ``cycle`` (the loop returns to the same state, battery included, with a
    manager event and no goal), ``stall`` (the plan's next controllable
    event disabled by the claimed automaton) and, for a witness of
    ``mission-reachable``, ``reached`` (the goal true at the end of a
    realisable replay).

Successors, memoised
    :meth:`EnergySimulator.successors` (the certificate checker's and the
    confirmation searches' step) splits a state's successors into what the
    battery counter does not change -- the events the plants, supervisors
    and manager allow (bit sets per automaton state, built once from
    :meth:`Automaton.step`), the next automata and manager state, the
    energy drop, the whereabouts, the phase ended -- memoised per (plan,
    simulator state, whereabouts) (at most ``MOVES_MEMO`` entries), and
    what it does: the monitor's filter (its levels memoised per plan and
    whereabouts), the counter's arithmetic and the replanner's groups of
    gauge readings.  A test holds it equal to :meth:`possible` and
    :meth:`after` event by event.

What is shared with the checker, what is not
    Shared: the automata (:meth:`Automaton.step`), the policy, mission and
    consumption readers, the predicate parser, the planner (the replanner the
    vehicle runs) and the task list of a plan
    (:func:`verifier.mission.plan_events.plan_tasks`).  Not shared: the
    compiled manager, the plan graph, the energy tables, the decision cache,
    the level arithmetic (:mod:`verifier.mission.energy` is not called), the
    exact re-check and the search.

Limitations
    Plain Python: a few thousand states a second; the confirmation searches
    are bounded by ``max_states`` (more is "not confirmed").  The trace's text
    format (plan labels, battery ``[x, y]``, whereabouts) is the interface to
    the checker's counterexamples.
"""

from __future__ import annotations

import copy
import fnmatch
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

from ..errors import ModelError, ReplayError
from ..formats.policy import Level
from .plan_events import TaskKind, plan_tasks
from .planner import Consumption, Resume, replan
from .simulator import Confirmation, SimState, Simulator

__all__ = ["EnergySimulator", "BatteryState", "plan_label", "where_label", "DEAD", "build_energy_simulator"]

#: The counter of a dead battery (real charge below 0).
DEAD = -1
#: Float comparisons (as :mod:`verifier.mission.energy` documents them).
_EPS = 1e-9
#: Most entries of the memo of the battery-free successors (:meth:`EnergySimulator._moves`) before it is emptied.
MOVES_MEMO = 1 << 14
#: The whereabouts: ("launch",), ("on", t), ("end", t), ("home",).
LAUNCH = ("launch",)
HOME = ("home",)


@dataclass(frozen=True, slots=True)
class BatteryState:
    """One state of the replayed system: the simulator's state, the plan, whereabouts and battery counter."""

    sim: SimState
    order: tuple[int, ...]
    where: tuple
    low: int
    high: int

    @property
    def dead(self) -> bool:
        return self.low == DEAD


def plan_label(order: Sequence[int]) -> str:
    """A plan as the checker's traces name it: ``F1 -> F4 -> F3`` (``(straight home)`` when empty)."""
    return "F" + " -> F".join(str(p) for p in order) if order else "(straight home)"


def where_label(where: tuple, tasks) -> str:
    """The whereabouts as the checker's traces write them."""
    if where == LAUNCH:
        return "launch"
    if where == HOME:
        return "flying home (return charged)"
    return f"{'end of' if where[0] == 'end' else 'on'} {tasks[where[1]].label}"


class EnergySimulator:
    """The reference simulator with a battery, its monitor and the replanner.

    Parameters
    ----------
    base : Simulator
        The simulator of the initial plan (plants, environment, supervisors,
        policy, mission, nominal events).
    mission : Mission
    order : sequence of int
        The initial plan (the check's).
    battery, resolution, tolerance : float
        Initial charge, energy per level, relative uncertainty of every leg.
    consumption : Consumption
    margin : str
        ``nominal`` (the replanner plans with the predicted energies) or
        ``upper`` (with their upper figure).
    replanning, monitor : bool
    """

    def __init__(self, base: Simulator, mission, order, *, battery: float, resolution: float, tolerance: float,
                 consumption: Consumption, margin: str = "nominal", replanning: bool = True, monitor: bool = False):
        if resolution <= 0 or battery < 0 or not 0 <= tolerance < 1:
            raise ModelError("battery replay: resolution > 0, battery >= 0 and 0 <= tolerance < 1 are needed")
        if margin not in ("nominal", "upper"):
            raise ModelError(f"battery replay: unknown margin {margin!r}")
        self.base = base
        self.mission = mission
        self.battery = float(battery)
        self.r = float(resolution)
        self.tol = float(tolerance)
        self.consumption = consumption
        self.margin = margin
        self.replanning = replanning
        self.monitor = monitor
        self.top = int(math.floor(self.battery / self.r + _EPS))  # the highest gauge reading
        self.follows = {m.name: m.follows_plan for m in base.policy.modes}
        self._sims: dict[tuple, Simulator] = {}
        self._decisions: dict[tuple, tuple] = {}
        #: memo of :meth:`_moves` ((plan, manager and automata, whereabouts) -> the battery-free successors),
        #: of :meth:`_thresholds` ((plan, whereabouts) -> monitor levels) and of the replanner's groups
        self._moves_memo: dict[tuple, tuple] = {}
        self._thresholds_memo: dict[tuple, tuple] = {}
        self._groups_memo: dict[tuple, tuple] = {}
        self._switch_memo: dict[tuple, bool] = {}
        self._enabling_memo: tuple | None = None
        self.initial_order = tuple(order)
        self._sims[self.initial_order] = base
        if tuple(base.tasks) != tuple(plan_tasks(mission, self.initial_order)):
            raise ModelError("battery replay: the simulator's plan is not the plan of the given order")
        if monitor and ("wrn_btr" not in base.kind or "G_btr" not in base.names):
            raise ModelError("battery replay: the monitor needs the event wrn_btr and the automaton G_btr")

    # -- plans ---------------------------------------------------------------------------------

    def sim(self, order) -> Simulator:
        """The simulator flying ``order`` (a copy of the base one with that plan)."""
        order = tuple(order)
        s = self._sims.get(order)
        if s is None:
            s = copy.copy(self.base)
            s.set_plan(plan_tasks(self.mission, order))
            self._sims[order] = s
        return s

    @property
    def planning(self) -> Consumption:
        """The consumption the replanner prices with: every power and energy figure times ``1 + tol`` (upper)."""
        c = self.consumption
        if self.margin == "nominal" or self.tol == 0:
            return c
        f = 1 + self.tol
        return replace(c, **{x.name: getattr(c, x.name) * f for x in fields(c) if x.name not in ("speed", "reserve")})

    def decision(self, order: tuple, phase: int, reading: int) -> tuple[int, ...]:
        """The full plan after the replanner's answer at the end of ``phase`` for gauge ``reading``."""
        i = order.index(phase)
        key = (order[:i + 1], reading)
        hit = self._decisions.get(key)
        if hit is None:
            r = replan(self.mission, Resume(phase), reading * self.r, self.planning, done=order[:i])
            hit = self._decisions[key] = order[:i + 1] + tuple(r.order)
        return hit

    # -- energies ------------------------------------------------------------------------------

    def _travel(self, a, b, payload=None) -> float:
        d = a.distance(b)
        return self.consumption.travel(d) if payload is None else self.consumption.travel(d, payload)

    def _points(self, where, tasks):
        if where == LAUNCH:
            return (self.mission.launch,)
        if where == HOME:
            return (self.mission.recovery,)
        tk = tasks[where[1]]
        return (tk.end,) if where[0] == "end" else (tk.start, tk.end)

    def home_energy(self, where, tasks) -> float:
        """Predicted energy home from the farthest point of ``where`` (0 when flying home)."""
        if where == HOME:
            return 0.0
        return max(self._travel(p, self.mission.recovery) for p in self._points(where, tasks))

    def charge(self, x: BatteryState, e: str):
        """``(predicted energy, new whereabouts, phase ended or None)`` of event ``e`` at ``x``."""
        sim = self.sim(x.order)
        st = x.sim
        r = sim.ref(st.cursor) if st.goal is None and self.follows[st.mode] else None
        if r is not None and r[0] == e:
            t = r[2]
            tk = sim.tasks[t]
            if e.startswith("st_"):
                return self._travel(tk.start, tk.end, tk.payload), ("on", t), None
            if e.startswith("end_"):
                last = tk.kind is TaskKind.PHASE and tk.number == len(self.mission.phase(tk.phase).tasks)
                return 0.0, ("end", t), (tk.phase if last else None)
            return 0.0, x.where, None
        if x.where == HOME:
            return 0.0, x.where, None
        pts = self._points(x.where, sim.tasks)
        if e in ("st_mup", "st_md"):
            return self.consumption.travel(max(abs(p.z) for p in pts)), x.where, None
        if e == "st_mr":
            return self.home_energy(x.where, sim.tasks), HOME, None
        if e == "st_m":
            return (self._travel(pts[0], pts[-1]) if len(pts) == 2 else 0.0), x.where, None
        return 0.0, x.where, None

    def drop(self, energy: float) -> tuple[int, int]:
        """Least and greatest number of levels a leg of predicted ``energy`` removes."""
        lo, hi = energy * (1 - self.tol), energy * (1 + self.tol)
        return int(math.floor(lo / self.r + _EPS)), int(math.ceil(hi / self.r - _EPS))

    def _level_below(self, x: BatteryState, need: float) -> bool:
        """The counter's lower bound is below ``need`` (``a r < need``)."""
        return x.low < math.ceil(need / self.r - _EPS)

    def _thresholds(self, order: tuple, where: tuple) -> tuple[int, int]:
        """The monitor's two levels at ``where`` in plan ``order``: ``wrn_btr`` is forced below the first (the way
        home + reserve + the largest leg + one level), ``ctr_btr`` allowed below the second (home + reserve).

        A level ``L`` for an energy ``need`` is ``ceil(need / r)``: the lower bound ``a`` is below ``need`` (``a r <
        need``) exactly when ``a < L``.  Memoised per ``(order, where)``.
        """
        key = (order, where)
        hit = self._thresholds_memo.get(key)
        if hit is None:
            sim = self.sim(order)
            c = self.consumption
            home = self.home_energy(where, sim.tasks) * (1 + self.tol)
            biggest = max((self._travel(t.start, t.end, t.payload) * (1 + self.tol) for t in sim.tasks), default=0.0)
            hit = self._thresholds_memo[key] = (int(math.ceil((home + c.reserve + biggest + self.r) / self.r - _EPS)),
                                                int(math.ceil((home + c.reserve) / self.r - _EPS)))
        return hit

    def _monitor(self, x: BatteryState):
        """``(wrn_btr forced, ctr_btr allowed)`` at ``x`` (the battery monitor)."""
        sim = self.sim(x.order)
        warn, critical = self._thresholds(x.order, x.where)
        i = sim.names.index("G_btr")
        nominal = sim.automata[i].states[x.sim.q[i]] == "N"
        forced = nominal and sim.plant_enabled(x.sim.q, "wrn_btr") and x.low < warn
        return forced, x.low < critical

    # -- states and steps ------------------------------------------------------------------------

    def initial(self) -> BatteryState:
        a = int(math.floor(self.battery / self.r + _EPS))
        b = int(math.ceil(self.battery / self.r - _EPS))
        return BatteryState(self.base.initial(), self.initial_order, LAUNCH, a, b)

    def possible(self, x: BatteryState, e: str) -> str | None:
        """Why ``e`` cannot happen at ``x`` (None: it can)."""
        sim = self.sim(x.order)
        st = x.sim
        if x.dead:
            return "the battery is exhausted"
        if st.goal is not None:
            return f"the mission is over (goal {st.goal})"
        if sim.kind[e]:
            if not sim.enabled(st.q, e):
                return f"disabled by {', '.join(sim.disablers(st.q, e))}"
            lev = sim.level(st, e)
            if lev is not Level.SELECT:
                return f"the manager does not select it (level {lev.name.lower()} in mode {st.mode}, stage {st.stage + 1})"
        elif not sim.plant_enabled(st.q, e):
            return "not possible in the plants"
        if self.monitor:
            forced, critical = self._monitor(x)
            if forced and e != "wrn_btr":
                return "the battery monitor raises wrn_btr first (low battery)"
            if e == "ctr_btr" and not critical:
                return "the battery monitor raises ctr_btr only below the way home plus the reserve"
        return None

    def after(self, x: BatteryState, e: str) -> list[BatteryState]:
        """Every successor of ``x`` by ``e`` (assumed possible): dead / alive battery, one per replanner answer."""
        sim = self.sim(x.order)
        energy, where, phase = self.charge(x, e)
        st = sim.step(x.sim, e)
        a, b = x.low, x.high
        if energy > 0:
            dmin, dmax = self.drop(energy)
            a, b = a - dmax, b - dmin
        out = []
        if a < 0:
            out.append(BatteryState(st, x.order, where, DEAD, DEAD))
        if b < 0:
            return out
        a = max(a, 0)
        if not (self.replanning and phase is not None and st.goal is None and self.follows[st.mode]):
            out.append(BatteryState(st, x.order, where, a, b))
            return out
        groups: list[list] = []
        for g in range(a, min(b, self.top) + 1):
            order = self.decision(x.order, phase, g)
            if groups and groups[-1][0] == order:
                groups[-1][2] = g
            else:
                groups.append([order, g, g])
        for order, g1, g2 in groups:
            out.append(BatteryState(self._switch(st, x.order, order), order, where, g1, min(b, g2 + 1)))
        return out

    def _switch(self, st: SimState, old: tuple, new: tuple) -> SimState:
        """The state ``st`` of the plan ``old`` in the plan ``new`` (the same events so far)."""
        if new == old:
            return st
        so, sn = self.sim(old), self.sim(new)
        cur = st.cursor
        if cur is None or cur[0] != "main" or cur[1] < 1:
            raise ModelError(f"replanning to {plan_label(new)} away from the main sequence of the plan")
        if so.main[:cur[1]] != sn.main[:cur[1]] or so.tasks[:so.main[cur[1] - 1][2] + 1] != \
                sn.tasks[:so.main[cur[1] - 1][2] + 1]:
            raise ModelError(f"replanning from {plan_label(old)} to {plan_label(new)}: the plans differ before "
                             "the phase end")
        return st

    def successors(self, x: BatteryState, allowed: frozenset | None = None, *, same_plan: bool = False):
        """Every ``(event, state)`` of the checked semantics (``allowed``: uncontrollable events admitted).

        The same successors as :meth:`possible` and :meth:`after` give event by
        event (a test holds the two equal), computed in two parts: what does
        not depend on the battery counter (:meth:`_moves`: the events the
        plants, supervisors and the manager allow, the automata's and the
        manager's next state, the energy drop, the whereabouts, the phase
        ended), memoised per plan, simulator state and whereabouts; then, per
        state, the monitor's filter, the counter's arithmetic and the
        replanner's groups of gauge readings (memoised per plan, phase and
        readings).
        """
        if x.dead or x.sim.goal is not None:
            return []
        moves, gauge = self._moves(x.order, x.sim, x.where)
        forced = critical = False
        if self.monitor:
            warn, crit = self._thresholds(x.order, x.where)
            forced, critical = gauge and x.low < warn, x.low < crit
        out = []
        for e, ctrl, tag, st, dmin, dmax, where, phase in moves:
            if not ctrl and allowed is not None and e not in allowed:
                continue
            if tag is not None and tag[1]:  # a supervisor disables an uncontrollable event
                raise tag[0]
            if self.monitor and ((forced and e != "wrn_btr") or (e == "ctr_btr" and not critical)):
                continue
            if tag is not None:  # the step fails
                raise tag[0]
            a, b = x.low - dmax, x.high - dmin
            if a < 0:
                out.append((e, BatteryState(st, x.order, where, DEAD, DEAD)))
            if b < 0:
                continue
            a = max(a, 0)
            if phase is None:
                out.append((e, BatteryState(st, x.order, where, a, b)))
                continue
            groups = self._groups(x.order, phase, a, b)
            for order, _g1, _g2 in groups:
                self._check_switch(st, x.order, order)
            out.extend((e, BatteryState(st, order, where, g1, g2)) for order, g1, g2 in groups
                       if not same_plan or order == x.order)
        return out

    def _moves(self, order: tuple, st: SimState, where: tuple) -> tuple:
        """``(moves, gauge)``: the battery-free part of the successors of a live state (memoised).

        ``moves``: per event, in the simulator's order (controllable first),
        that :meth:`possible` admits but for the battery monitor,
        ``(event, controllable, error, next SimState, least drop, greatest
        drop, next whereabouts, phase ended where the replanner is asked or
        None)``; ``error`` is ``(exception, before the monitor)``, what
        :meth:`successors` raises when it reaches that event (an uncontrollable
        event a supervisor disables: whatever the monitor says; a step that
        fails: if the monitor admits the event), else None.  ``gauge``: ``wrn_btr`` may be forced here
        (``G_btr`` nominal and ``wrn_btr`` possible in the plants).
        """
        key = (order, st, where)
        memo = self._moves_memo
        hit = memo.get(key)
        if hit is not None:
            return hit
        if len(memo) >= MOVES_MEMO:  # bounded: a checker that visits the states part by part needs one entry
            memo.clear()
        sim = self.sim(order)
        x = BatteryState(st, order, where, 0, 0)  # the battery is not read below
        q = st.q
        events, tables, n_plants = self._enabling()
        on = plant_on = -1
        for i, row in enumerate(tables):
            on &= row[q[i]]
            if i + 1 == n_plants:
                plant_on = on
        moves = []
        for e, ctrl, bit in events:
            if ctrl:
                if not on & bit or sim.level(st, e) is not Level.SELECT:
                    continue
            elif not plant_on & bit:
                continue
            elif not on & bit:
                err = ModelError(f"supervisor {', '.join(sim.disablers(q, e))} disables uncontrollable '{e}'")
                moves.append((e, ctrl, (err, True), None, 0, 0, None, None))
                continue
            try:
                energy, nw, phase = self.charge(x, e)
                ns = sim.step(st, e)
            except ModelError as exc:
                moves.append((e, ctrl, (exc, False), None, 0, 0, None, None))
                continue
            dmin, dmax = self.drop(energy) if energy > 0 else (0, 0)
            asked = phase if self.replanning and phase is not None and ns.goal is None and self.follows[ns.mode] \
                else None
            moves.append((e, ctrl, None, ns, dmin, dmax, nw, asked))
        gauge = False
        if self.monitor:
            i = sim.names.index("G_btr")
            gauge = sim.automata[i].states[q[i]] == "N" and sim.plant_enabled(q, "wrn_btr")
        hit = memo[key] = (tuple(moves), gauge)
        return hit

    def _enabling(self) -> tuple:
        """``(events, tables, n_plants)``: per event of the simulator, in its order, ``(name, controllable,
        bit)``; per automaton (plants first, as the simulator orders them) and state the bits of the events it
        does not forbid there (those it defines, and every event outside its alphabet), from
        :meth:`Automaton.step` (built once: every plan's simulator has the base one's automata)."""
        if self._enabling_memo is None:
            base = self.base
            order = base.controllable + base.uncontrollable
            bit = {e: 1 << k for k, e in enumerate(order)}
            full = (1 << len(order)) - 1
            tables = []
            for a in base.automata:
                alphabet = [e.name for e in a.events if e.name in bit]
                outside = full & ~sum(bit[e] for e in alphabet)
                tables.append(tuple(outside | sum(bit[e] for e in alphabet if a.step(s, e) is not None)
                                    for s in range(len(a.states))))
            self._enabling_memo = (tuple((e, base.kind[e], bit[e]) for e in order), tuple(tables), base.n_plants)
        return self._enabling_memo

    def _groups(self, order: tuple, phase: int, a: int, b: int) -> tuple:
        """The replanner's answers for the gauge readings ``a..min(b, top)``: ``(plan, low, high)`` per run of
        consecutive readings with the same answer, the battery tightened to the cells read (memoised)."""
        key = (order, phase, a, b)
        hit = self._groups_memo.get(key)
        if hit is None:
            groups: list[list] = []
            for g in range(a, min(b, self.top) + 1):
                new = self.decision(order, phase, g)
                if groups and groups[-1][0] == new:
                    groups[-1][2] = g
                else:
                    groups.append([new, g, g])
            hit = self._groups_memo[key] = tuple((new, g1, min(b, g2 + 1)) for new, g1, g2 in groups)
        return hit

    def _check_switch(self, st: SimState, old: tuple, new: tuple) -> None:
        """:meth:`_switch`'s refusal, memoised per plans and cursor (it reads nothing else)."""
        if new == old:
            return
        key = (old, new, st.cursor)
        if key not in self._switch_memo:
            self._switch(st, old, new)
            self._switch_memo[key] = True

    def search(self, start: BatteryState, goal, allowed: frozenset | None, *, same_plan: bool = False,
               max_states: int = 200_000):
        """Depth-first search for a state with ``goal(state)``: True, False, or None (more than ``max_states``)."""
        seen = {start}
        stack = [start]
        while stack:
            s = stack.pop()
            if goal(s):
                return True
            for _e, t in self.successors(s, allowed, same_plan=same_plan):
                if t not in seen:
                    if len(seen) >= max_states:
                        return None
                    seen.add(t)
                    stack.append(t)
        return False

    # -- presentation ----------------------------------------------------------------------------

    def battery_text(self, x: BatteryState) -> str:
        return "exhausted" if x.dead else f"[{x.low * self.r:g}, {x.high * self.r:g}]"

    def fields_of(self, x: BatteryState) -> dict[str, str]:
        """Every automaton's state, the mode, the plan, the battery and the whereabouts (the trace's columns)."""
        sim = self.sim(x.order)
        d = sim.names_of(x.sim)
        d["manager.mode"] = x.sim.mode
        d["manager.plan"] = plan_label(x.order)
        d["battery"] = self.battery_text(x)
        d["whereabouts"] = where_label(x.where, sim.tasks)
        return d

    # -- replay and confirmation ----------------------------------------------------------------

    def replay_steps(self, steps: Sequence[Mapping], initial: Mapping[str, str] | None = None, *,
                     realisable: bool = True):
        """Replay recorded steps; the states visited and the exact charge interval after each.

        Each step is a dict with ``event``, optionally ``issuer`` and ``states``
        (the trace's columns).  Raises :class:`~verifier.errors.ReplayError` at
        the first event that cannot happen, the first recorded state that is
        none of the simulator's successors, or (``realisable``) the first step
        no choice of consumptions inside the tolerance realises.  With
        ``realisable`` False a run of the abstraction that no real run follows
        replays too (its intervals are then empty: low above high).
        """
        x = self.initial()
        if initial is not None:
            self._compare(0, "initial state", [x], initial)
        lo = hi = self.battery
        visited, exact = [x], [(lo, hi)]
        for i, step in enumerate(steps, 1):
            e, who = step["event"], step.get("issuer")
            sim = self.sim(x.order)
            if e not in sim.kind:
                raise ReplayError(f"step {i}: unknown event '{e}'")
            if who is not None and who != ("manager" if sim.kind[e] else "environment"):
                raise ReplayError(f"step {i} '{e}': issued by {who}, but it is "
                                  f"{'controllable' if sim.kind[e] else 'uncontrollable'}")
            why = self.possible(x, e)
            if why is not None:
                raise ReplayError(f"step {i} '{e}': {why}")
            energy = self.charge(x, e)[0]
            cands = self.after(x, e)
            x = self._compare(i, f"step {i} '{e}'", cands, step.get("states"))
            if energy > 0:
                lo, hi = lo - energy * (1 + self.tol), hi - energy * (1 - self.tol)
            if x.dead:
                hi = min(hi, -_EPS)
            else:
                lo, hi = max(lo, x.low * self.r), min(hi, x.high * self.r)
            if lo > hi + _EPS and realisable:
                raise ReplayError(f"step {i} '{e}': no consumption inside the tolerance gives the battery "
                                  f"{self.battery_text(x)}")
            visited.append(x)
            exact.append((lo, hi))
        return visited, exact

    def _compare(self, i: int, where: str, cands: list[BatteryState], recorded) -> BatteryState:
        if not cands:
            raise ReplayError(f"{where}: no successor (the battery is certainly exhausted)")
        if recorded is None:
            if len(cands) > 1:
                raise ReplayError(f"{where}: {len(cands)} successors and no recorded state to choose")
            return cands[0]
        diffs = []
        for y in cands:
            now = self.fields_of(y)
            bad = {k: (now.get(k), v) for k, v in recorded.items()
                   if now.get(k) != v and not (k == "battery" and _same_battery(now.get(k), v))}
            if not bad:
                return y
            diffs.append(bad)
        best = min(diffs, key=len)
        text = "; ".join(f"{k} is '{a}', trace says '{b}'" for k, (a, b) in sorted(best.items()))
        alts = ""
        if len(cands) > 1:
            alts = " (simulated successors: " + ", ".join(
                f"{plan_label(y.order)} {self.battery_text(y)}" for y in cands) + ")"
        raise ReplayError(f"{where}: {text}{alts}")

    def _cycle(self, claim, steps, visited) -> Confirmation:
        """A loop from step ``loop_start`` back to the same state (battery included), a manager event, no goal."""
        text = claim.get("goal")
        if not text:
            return Confirmation(False, "the claim names no goal")
        k = int(claim.get("loop_start", -1))
        if not 0 <= k < len(steps):
            return Confirmation(False, "the cycle has no start")
        if visited[k] != visited[-1]:
            return Confirmation(False, "the loop does not return to its first state (battery included)")
        if not any(self.base.kind[s["event"]] for s in steps[k:]):
            return Confirmation(False, "the loop has no manager event")
        if any(_holds(self, text, x) for x in visited[k:]):
            return Confirmation(False, "the loop passes through a goal")
        return Confirmation(True, "confirmed: a cycle with a manager event outside the goal")

    def _stall(self, claim, final: BatteryState) -> Confirmation:
        """The plan's next event is controllable, disabled by the claimed automaton in the claimed state."""
        sim = self.sim(final.order)
        if final.dead:
            return Confirmation(False, "the battery is exhausted")
        r = sim.ref(final.sim.cursor) if self.follows[final.sim.mode] and final.sim.goal is None else None
        if r is None or not r[1]:
            return Confirmation(False, "the plan's next event is not a controllable one in the plan mode")
        if r[0] != claim.get("event"):
            return Confirmation(False, f"the next event is '{r[0]}', not '{claim.get('event')}'")
        dis = sim.disablers(final.sim.q, r[0])
        comp = claim.get("component")
        if comp not in dis:
            return Confirmation(False, f"'{comp}' does not disable '{r[0]}' (disablers: {dis})")
        i = sim.names.index(comp)
        if sim.automata[i].states[final.sim.q[i]] != claim.get("state"):
            return Confirmation(False, f"'{comp}' is in '{sim.automata[i].states[final.sim.q[i]]}'")
        if any(fnmatch.fnmatchcase(comp, p) for p in claim.get("wait_for", ())):
            return Confirmation(False, f"'{comp}' is one of the automata waited for")
        return Confirmation(True, f"confirmed: '{r[0]}' disabled by {', '.join(dis)}")

    def confirm(self, steps: Sequence[Mapping], claim: Mapping[str, Any], *, initial=None,
                max_states: int = 200_000) -> Confirmation:
        """Replay ``steps`` and confirm ``claim`` at their end (see the module note)."""
        try:
            visited, exact = self.replay_steps(steps, initial)
        except (ReplayError, ModelError) as exc:
            return Confirmation(False, f"trace does not replay: {exc}")
        final = visited[-1]
        lo = exact[-1][0]
        kind = claim.get("kind")
        allowed = frozenset(claim["allowed"]) if claim.get("allowed") is not None else None
        sim = self.sim(final.order)
        k0 = claim.get("restricted_from")
        if allowed is not None and k0 is not None:
            for k, step in enumerate(steps):
                if k >= k0 and not sim.kind[step["event"]] and step["event"] not in allowed:
                    return Confirmation(False, f"step {k + 1} '{step['event']}' is outside the environment assumption")
        try:
            if kind == "cycle":
                return self._cycle(claim, steps, visited)
            if kind == "stall":
                return self._stall(claim, final)
            if kind == "energy-unsafe":
                if final.dead:
                    return Confirmation(True, f"confirmed: the battery may be exhausted (charge as low as {lo:.3f})")
                if final.sim.goal is not None:
                    return Confirmation(False, f"the final state is a goal ({final.sim.goal})")
                need = self.home_energy(final.where, sim.tasks) * (1 + self.tol) + self.consumption.reserve
                if lo < need:
                    return Confirmation(True, f"confirmed: the charge may be {lo:.3f}, below the {need:.3f} needed to "
                                              "fly home and keep the reserve")
                return Confirmation(False, f"the charge is at least {lo:.3f}, not below the {need:.3f} needed")
            if kind == "infeasible-plan":
                if len(visited) < 2 or visited[-2].order == final.order:
                    return Confirmation(False, "the last step is not a change of plan")
                r = self.search(final, lambda s: s.sim.goal == "plan", allowed, same_plan=True, max_states=max_states)
                if r is None:
                    return Confirmation(False, f"not confirmed: more than {max_states:,} states to search")
                return Confirmation(not r, "confirmed: the plan chosen cannot be flown to its end" if not r
                                    else "the plan chosen can be flown to its end")
            if kind == "reached":  # a witness: the goal true at its end (the steps replayed, realisable)
                text = claim.get("goal")
                if not text:
                    return Confirmation(False, "the claim names no goal")
                if not _holds(self, text, final):
                    return Confirmation(False, f"the goal '{text}' is false at the end of the witness")
                return Confirmation(True, f"confirmed: the witness reaches the goal '{text}'"
                                          + (" (with the battery exhausted)" if final.dead else ""))
            if kind in ("blocking", "unreachable"):
                text = claim.get("goal")
                if not text:
                    return Confirmation(False, "the claim names no goal")

                def is_goal(s: BatteryState) -> bool:
                    v = self.sim(s.order)
                    return v.holds(text, s.sim.q, v.manager_variables(s.sim))

                start = final if kind == "blocking" else visited[0]
                if kind == "blocking" and is_goal(final):
                    return Confirmation(False, "the final state is a goal")
                r = self.search(start, is_goal, allowed, max_states=max_states)
                if r is None:
                    return Confirmation(False, f"not confirmed: more than {max_states:,} states to search")
                what = "no goal reachable" if kind == "blocking" else "the goal is unreachable"
                return Confirmation(not r, f"confirmed: {what}" if not r else "a goal is reachable")
            if kind == "invariant":
                ok = sim.holds(claim["predicate"], final.sim.q, sim.manager_variables(final.sim))
                return Confirmation(not ok, "confirmed: the predicate is false" if not ok else "the predicate holds")
        except ModelError as exc:
            return Confirmation(False, f"not confirmed: {exc}")
        return Confirmation(False, f"unknown claim '{kind}'")


def build_energy_simulator(model_path, policy_path, mission_path, consumption_path, *, battery: float,
                           resolution: float | None = None, tolerance: float | None = None, margin: str = "nominal",
                           replanning: bool = True, monitor: bool = False, order=None, nominal=None,
                           environment: str | None = None) -> EnergySimulator:
    """An :class:`EnergySimulator` from the files alone (the audit's replay of witnesses and counterexamples).

    The base simulator is :func:`verifier.mission.simulator.build_simulator`'s
    (the model's specifications as supervisors); ``resolution`` and
    ``tolerance`` default to the consumption file's ``[energy]`` table
    (:func:`verifier.mission.energy.load_energy`, which only reads the file).
    """
    from ..formats.mission import read_mission
    from .energy import load_energy
    from .planner import plan
    from .simulator import DEFAULT_NOMINAL, build_simulator

    mission = read_mission(mission_path)
    order = tuple(order) if order else tuple(plan(mission).order)
    base = build_simulator(model_path, policy_path, mission_path, order=order,
                           nominal=DEFAULT_NOMINAL if nominal is None else tuple(nominal), environment=environment)
    e = load_energy(consumption_path, battery=battery, resolution=resolution, tolerance=tolerance)
    return EnergySimulator(base, mission, order, battery=e.battery, resolution=e.resolution, tolerance=e.tolerance,
                           consumption=e.consumption, margin=margin, replanning=replanning, monitor=monitor)


def _holds(es: EnergySimulator, text: str, x: BatteryState) -> bool:
    v = es.sim(x.order)
    return v.holds(text, x.sim.q, v.manager_variables(x.sim))


def _same_battery(a: str | None, b: str) -> bool:
    """Two battery texts that name the same interval (``[x, y]`` within rounding, or both exhausted)."""
    if a is None:
        return False
    if a == "exhausted" or b == "exhausted":
        return a == b
    try:
        xa = [float(t) for t in a.strip("[]").split(",")]
        xb = [float(t) for t in b.strip("[]").split(",")]
    except ValueError:
        return False
    return len(xa) == len(xb) == 2 and all(abs(p - q) <= 1e-6 * max(1.0, abs(p)) for p, q in zip(xa, xb))
