"""Reference simulator of the mission control loop: runs, scenarios, fault campaigns, replay.

Design note
-----------
Idea (thesis Table 6.2, section 5.4, Figure 5.4; ``docs/mission-manager.md`` sections 4 and 6)
    The thesis validated its manager by simulation.  This module is that
    simulation, written from the policy's text (:mod:`verifier.formats.policy`) and the
    plan's tasks, *independently* of the checker's encoding
    (:mod:`verifier.mission.joint`): it shares only :meth:`Automaton.step` (one lookup in
    a component's table), the policy and mission readers and the predicate
    parser.  It keeps the plants and the supervisors as separate automata, the
    manager as plain Python values (mode name, stage number, a cursor into the
    plan, the interrupted task), and interprets priority rules, guards,
    triggers and stages directly at every step.

    One loop iteration is Table 6.2: drain the queue of uncontrollable events
    (each updates plants, supervisors, plan and mode: lines 8-15), then choose
    the controllable event of highest priority (``select``, enabled by plants and
    supervisors: line 16; ties broken by a seeded ``random.Random``), issue it
    and update (lines 17-21).  When the manager has nothing to issue it waits,
    and the *vehicle* answers (:meth:`Simulator.vehicle`): a descent that has
    not yet reached the water reads ``in_h2o``, a surfacing or return that has
    not yet reached the surface reads ``out_h2o``, otherwise the running
    maneuver ends (``end_x``).  Nothing else happens by itself: faults,
    obstacles and replanning come from a scenario script or a fault campaign.
    A run ends in a goal (``plan``, or a cancel mode's name), *blocked* (the
    manager waits and the vehicle has nothing to do) or at the step limit.

Replay (the independent check of every counterexample)
    :meth:`Simulator.confirm` re-executes a checker's trace step by step in the
    *free* semantics of the checks (an uncontrollable event may occur whenever
    the plants allow it; a controllable one only if plants and supervisors allow
    it and the simulator's own priority evaluation puts it at ``select``),
    compares every recorded automaton state and manager variable, and then
    confirms the claim at the end of the trace with its own search
    (:meth:`Simulator.search`): no goal reachable (``blocking``, ``unreachable``),
    a cycle with a manager event outside the goal (``cycle``), the plan's next
    event disabled in the plan mode (``stall``), a predicate false
    (``invariant``), or -- for a witness -- the goal true at its end
    (``reached``).  A trace it cannot replay or a claim it cannot confirm is
    reported as such: the checks then fail with an internal error.

Scenarios
    Scripted runs (TOML files, ``[[at]]`` actions, ``[expect]``) are read and
    checked by :mod:`verifier.mission.scenario`; :meth:`Simulator.run` fires
    their actions.

Limitations
    The vehicle model is a handful of rules, not a dynamic model; timing is
    absent (a maneuver ends when the manager waits).  Replanning is a scripted
    action (the thesis's power estimator is not modelled); the battery, its
    monitor and the replanner at the phase ends, as the checks model them, are
    replayed by :mod:`verifier.mission.energy_replay` on top of this simulator.  The confirmation
    searches are plain Python (a few thousand states a second), bounded by
    ``max_states``.
"""

from __future__ import annotations

import fnmatch
import random
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..model.automaton import Automaton
from ..errors import ModelError, ReplayError
from ..formats.policy import NEXT, Level, Policy, Then, load_policy
from ..formats.text import resolved
from ..model.predicate import parse_predicate

__all__ = [
    "SimState",
    "Simulator",
    "SimStep",
    "SimRun",
    "Campaign",
    "Confirmation",
    "build_simulator",
    "DEFAULT_NOMINAL",
    "SENSOR_ORDER",
]

DEFAULT_NOMINAL = ("in_h2o", "out_h2o", "end_*", "dt_col", "ok_col")
#: The events the vehicle produces by itself when the manager waits (depth readings, ends of maneuvers).
VEHICLE_ANSWERS = ("in_h2o", "out_h2o", "end_*")
#: Largest ``max_steps`` a scenario may ask for (bounds the time of a cycling run).
MAX_STEPS = 1_000_000
SENSOR_ORDER = ("bat", "cam", "ctd", "gps")
MANAGER_FIELDS = ("manager.mode", "manager.stage", "manager.task", "manager.next", "manager.goal")


@dataclass(frozen=True)
class Confirmation:
    ok: bool
    message: str

    def __bool__(self) -> bool:
        return self.ok


@dataclass(frozen=True, slots=True)
class SimState:
    """One state of the simulated system.

    ``q`` holds every automaton's state index (plants, then supervisors);
    ``cursor`` is ``("main", i)`` or ``("restart", task, j)`` in the plan mode,
    None elsewhere; ``saved_task`` / ``saved_cursor`` what a ``resume`` /
    ``continue`` mode returns to; ``goal`` the goal reached, if any.
    """

    q: tuple[int, ...]
    mode: str
    stage: int = 0
    cursor: tuple | None = None
    saved_task: int | None = None
    saved_cursor: tuple | None = None
    goal: str | None = None


@dataclass(frozen=True)
class SimStep:
    """One logged event of a run."""

    index: int
    event: str
    issuer: str
    mode: str
    stage: str
    task: str
    next: str
    goal: str | None = None
    note: str = ""

    def to_json(self) -> dict:
        d = {"step": self.index, "event": self.event, "issuer": self.issuer, "mode": self.mode, "stage": self.stage,
             "task": self.task, "next": self.next}
        if self.goal:
            d["goal"] = self.goal
        if self.note:
            d["note"] = self.note
        return d


@dataclass(frozen=True)
class SimRun:
    """A finished run: its outcome and log."""

    outcome: str  # a goal name, "blocked" or "limit"
    steps: tuple[SimStep, ...]
    reason: str = ""
    phases_done: tuple[int, ...] = ()
    modes: tuple[str, ...] = ()
    plan_check: dict | None = None
    replans: tuple[dict, ...] = ()
    seed: int | None = None
    faults: tuple[str, ...] = ()
    violations: tuple[str, ...] = ()

    @property
    def failed(self) -> bool:
        """Blocked, at the step limit, or a goal that breaks an end-of-mission invariant."""
        return self.outcome in ("blocked", "limit") or bool(self.violations)

    @property
    def cause(self) -> str | None:
        """Why the run failed, in words that group equal failures (None: it did not)."""
        if self.outcome in ("blocked", "limit"):
            return f"{self.outcome}: {self.reason}" if self.outcome == "blocked" else "limit: no goal within the step limit"
        return self.violations[0] if self.violations else None

    @property
    def events(self) -> list[str]:
        return [s.event for s in self.steps]

    def mismatches(self, expect: Mapping[str, Any]) -> list[str]:
        """What differs from an ``[expect]`` table (empty list: as expected)."""
        out = []
        if "goal" in expect and expect["goal"] != self.outcome:
            out.append(f"outcome {self.outcome!r}, expected {expect['goal']!r}" + (f" ({self.reason})" if self.reason else ""))
        if "phases" in expect and list(expect["phases"]) != list(self.phases_done):
            out.append(f"phases completed {list(self.phases_done)}, expected {list(expect['phases'])}")
        if "modes" in expect and list(expect["modes"]) != list(self.modes):
            out.append(f"modes entered {list(self.modes)}, expected {list(expect['modes'])}")
        for e in expect.get("events", ()):
            if e not in self.events:
                out.append(f"event {e!r} never occurred")
        for e in expect.get("never", ()):
            if e in self.events:
                out.append(f"event {e!r} occurred")
        return out

    def to_json(self) -> dict:
        d = {"outcome": self.outcome, "reason": self.reason, "length": len(self.steps),
             "phases_done": list(self.phases_done), "modes": list(self.modes),
             "steps": [s.to_json() for s in self.steps]}
        if self.plan_check is not None:
            d["plan_check"] = self.plan_check
        if self.replans:
            d["replans"] = list(self.replans)
        if self.seed is not None:
            d["seed"] = self.seed
        if self.faults:
            d["faults"] = list(self.faults)
        if self.violations:
            d["violations"] = list(self.violations)
        return d


@dataclass(frozen=True)
class Campaign:
    """Result of N seeded random runs with injected disturbances.

    ``causes`` groups every failed run (blocked, at the step limit, or a goal
    that breaks an end-of-mission invariant) by its cause
    (:attr:`SimRun.cause`): per cause the number of runs, the first run's
    index and seed, its injected events and its length, most frequent first.
    """

    runs: int
    seed: int
    outcomes: dict[str, int]
    first_blocked: SimRun | None
    first_blocked_index: int | None
    faults: tuple[str, ...]
    rate: float
    max_faults: int
    causes: tuple[dict, ...] = ()
    interleave: float = 0.0
    violated: int = 0

    @property
    def blocked(self) -> int:
        return self.outcomes.get("blocked", 0) + self.outcomes.get("limit", 0)

    @property
    def failed(self) -> int:
        """Runs that blocked, hit the step limit or broke an end-of-mission invariant."""
        return sum(c["runs"] for c in self.causes)

    @classmethod
    def merge(cls, parts: Sequence["Campaign"]) -> "Campaign":
        """The campaign of consecutive parts (:meth:`Simulator.campaign` with ``first``) of one campaign.

        Causes are merged by name (runs added, the first run kept); the result
        equals the campaign run in one piece.

        Raises
        ------
        ValueError
            No part, or parts of campaigns with different settings.
        """
        parts = list(parts)
        if not parts:
            raise ValueError("no campaign part to merge")
        head = parts[0]
        for p in parts[1:]:
            if (p.seed, p.faults, p.rate, p.max_faults, p.interleave) != (head.seed, head.faults, head.rate,
                                                                           head.max_faults, head.interleave):
                raise ValueError("campaign parts with different settings")
        outcomes: dict[str, int] = {}
        causes: dict[str, dict] = {}
        for p in parts:
            for k, v in p.outcomes.items():
                outcomes[k] = outcomes.get(k, 0) + v
            for c in p.causes:
                have = causes.get(c["cause"])
                if have is None or c["first_run"] < have["first_run"]:
                    runs = c["runs"] + (have["runs"] if have else 0)
                    causes[c["cause"]] = {**c, "runs": runs}
                else:
                    have["runs"] += c["runs"]
        ordered = tuple(sorted(causes.values(), key=lambda c: (-c["runs"], c["first_run"])))
        firsts = [p for p in parts if p.first_blocked is not None]
        first = min(firsts, key=lambda p: p.first_blocked_index) if firsts else None
        return cls(sum(p.runs for p in parts), head.seed, outcomes, None if first is None else first.first_blocked,
                   None if first is None else first.first_blocked_index, head.faults, head.rate, head.max_faults,
                   ordered, head.interleave, sum(p.violated for p in parts))

    def to_json(self) -> dict:
        return {"runs": self.runs, "seed": self.seed, "rate": self.rate, "max_faults": self.max_faults,
                "interleave": self.interleave, "faults": list(self.faults),
                "outcomes": dict(sorted(self.outcomes.items())), "blocked": self.blocked,
                "violated": self.violated, "failed": self.failed, "causes": [dict(c) for c in self.causes],
                "first_blocked": None if self.first_blocked is None else
                {"run": self.first_blocked_index, **self.first_blocked.to_json()}}


# ====================================================================== the simulator


class Simulator:
    """The mission control loop over plants, supervisors, a policy and a plan.

    Parameters
    ----------
    plants, supervisors : sequence of Automaton
    policy : Policy
    tasks : sequence of PlanTask
        The plan (:func:`verifier.mission.plan_events.plan_tasks`).
    nominal : sequence of str
        Globs of the nominal uncontrollable events (the others are faults).
    mission : Mission, optional
        Needed only for scripted replanning.
    environment : sequence of Automaton
        Extra plants that restrict the uncontrollable events (the vehicle
        model, :mod:`verifier.mission.environment`): the same automata the
        checks compose with the plants.  None: the free environment.
    answers : sequence of str
        Globs of the uncontrollable events the vehicle produces by itself (the
        depth readings and the ends of maneuvers): the answers to a waiting
        manager, and what may interleave with its commands.  Every other
        uncontrollable event (faults, obstacles) comes from a script or a
        campaign.
    """

    def __init__(self, plants: Sequence[Automaton], supervisors: Sequence[Automaton], policy: Policy, tasks,
                 *, nominal: Sequence[str] = DEFAULT_NOMINAL, mission=None, environment: Sequence[Automaton] = (),
                 answers: Sequence[str] = VEHICLE_ANSWERS):
        self.environment = tuple(environment)
        self.environment_name = "free" if not self.environment else "+".join(a.name for a in self.environment)
        self.automata = tuple(plants) + self.environment + tuple(supervisors)
        self.n_plants = len(tuple(plants)) + len(self.environment)
        self.names = tuple(a.name for a in self.automata)
        self.policy = policy
        self.mission = mission
        self.kind: dict[str, bool] = {}
        self.having: dict[str, list[int]] = {}
        for i, a in enumerate(self.automata):
            for e in a.events:
                self.kind[e.name] = e.controllable
                self.having.setdefault(e.name, []).append(i)
        self.all_events = tuple(self.kind)
        self.controllable = tuple(e for e in self.all_events if self.kind[e])
        self.uncontrollable = tuple(e for e in self.all_events if not self.kind[e])
        self.nominal = frozenset(e for e in self.uncontrollable if any(fnmatch.fnmatchcase(e, p) for p in nominal))
        self.faults = tuple(e for e in self.uncontrollable if e not in self.nominal)
        self.answers = tuple(e for e in self.uncontrollable if any(fnmatch.fnmatchcase(e, p) for p in answers))
        #: every uncontrollable event the vehicle does not produce by itself: what a campaign injects
        self.disturbances = tuple(e for e in self.uncontrollable if e not in self.answers)
        self.sensors = tuple(s for s in SENSOR_ORDER if f"G_{s}" in {a.name for a in plants})
        self._pred_cache: dict[str, tuple] = {}
        self._mode = {m.name: m for m in policy.modes}
        self._plan_mode = next(m.name for m in policy.modes if m.follows_plan)
        self.set_plan(tasks)

    # -- plan -------------------------------------------------------------------------

    def set_plan(self, tasks, payload: Sequence[str] = ()) -> None:
        """Use ``tasks`` as the plan (``payload``: sensors on before its first task)."""
        self.tasks = tuple(tasks)
        on = [s for s in SENSOR_ORDER if s in payload]
        main = []
        for t, task in enumerate(self.tasks):
            want = [s for s in SENSOR_ORDER if getattr(task.payload, s)]
            for s in SENSOR_ORDER:
                if s in on and s not in want:
                    main.append((f"off_{s}", True, t))
            for s in SENSOR_ORDER:
                if s in want and s not in on:
                    main.append((f"on_{s}", True, t))
            on = want
            x = task.maneuver.suffix
            main.append((f"st_{x}", True, t))
            main.append((f"end_{x}", False, t))
        for s in SENSOR_ORDER:
            if s in on:
                main.append((f"off_{s}", True, len(self.tasks) - 1))
        self.main = tuple(main)

    def restart_events(self, t: int) -> tuple:
        task = self.tasks[t]
        x = task.maneuver.suffix
        evs = [(f"on_{s}", True, t) for s in SENSOR_ORDER if getattr(task.payload, s)]
        return tuple(evs) + ((f"st_{x}", True, t), (f"end_{x}", False, t))

    def ref(self, cursor) -> tuple | None:
        """``(event, controllable, task)`` at a plan cursor (None: the plan is done)."""
        if cursor is None:
            return None
        if cursor[0] == "main":
            return self.main[cursor[1]] if cursor[1] < len(self.main) else None
        seg = self.restart_events(cursor[1])
        return seg[cursor[2]]

    def after(self, cursor):
        if cursor[0] == "main":
            return ("main", cursor[1] + 1) if cursor[1] + 1 < len(self.main) else None
        t, j = cursor[1], cursor[2]
        if j + 1 < len(self.restart_events(t)):
            return ("restart", t, j + 1)
        # after a restarted task, the plan goes on after that task's end event
        last_end = max((i for i, ev in enumerate(self.main) if ev[2] == t and not ev[1]), default=None)
        if last_end is None or last_end + 1 >= len(self.main):
            return None
        return ("main", last_end + 1)

    # -- states -----------------------------------------------------------------------

    def initial(self) -> SimState:
        q = tuple(a.initial for a in self.automata)
        if not self.main:
            return SimState(q, self._plan_mode, goal="plan")
        return SimState(q, self._plan_mode, 0, ("main", 0))

    def names_of(self, st: SimState) -> dict[str, str]:
        return {a.name: a.states[q] for a, q in zip(self.automata, st.q)}

    def manager_variables(self, st: SimState) -> dict[str, str]:
        mode = self._mode[st.mode]
        r = self.ref(st.cursor) if mode.follows_plan and st.goal is None else None
        if r is not None:
            task = str(r[2])
        elif st.saved_task is not None and st.goal is None:
            task = str(st.saved_task)
        else:
            task = "none"
        return {
            "mode": st.mode,
            "stage": str(st.stage + 1),
            "task": task,
            "maneuver": self.tasks[int(task)].maneuver.suffix if task != "none" else "none",
            "next": r[0] if r else "none",
            "started": "yes" if r and r[0].startswith("end_") else "no",
            "goal": st.goal or "none",
        }

    def manager_fields(self, st: SimState) -> tuple[str, ...]:
        """The manager pseudo-components as the checker's traces record them."""
        v = self.manager_variables(st)
        mode = self._mode[st.mode]
        label = self.tasks[int(v["task"])].label if v["task"] != "none" else "none"
        stage = mode.stages[st.stage].name if st.goal is None else mode.stages[0].name
        return (st.mode, stage, label, v["next"], v["goal"])

    # -- predicates (own evaluator on names) ------------------------------------------

    def _ast(self, text: str):
        ast = self._pred_cache.get(text)
        if ast is None:
            ast = parse_predicate(text)
            self._pred_cache[text] = ast
        return ast

    def holds(self, text: str, q: tuple[int, ...], mvars: Mapping[str, str]) -> bool:
        """Predicate ``text`` at automaton states ``q`` and manager variables ``mvars``."""
        return self._value(self._ast(text), q, mvars)

    def _value(self, node, q, mvars) -> bool:
        tag = node[0]
        if tag == "const":
            return node[1]
        if tag == "not":
            return not self._value(node[1], q, mvars)
        if tag == "and":
            return all(self._value(n, q, mvars) for n in node[1])
        if tag == "or":
            return any(self._value(n, q, mvars) for n in node[1])
        name = node[1]
        if tag == "marked":
            i = self.names.index(name)
            return bool(self.automata[i].marked[q[i]])
        if name in mvars:
            val = mvars[name]
        else:
            try:
                i = self.names.index(name)
            except ValueError:
                raise ModelError(f"predicate: unknown automaton or variable '{name}'") from None
            val = self.automata[i].states[q[i]]
        r = val in node[2]
        return (not r) if node[3] else r

    # -- enabledness ---------------------------------------------------------------------

    def enabled(self, q, e: str) -> bool:
        """Every automaton having ``e`` defines it at ``q``."""
        return all(self.automata[i].step(q[i], e) is not None for i in self.having.get(e, ()))

    def plant_enabled(self, q, e: str) -> bool:
        return all(self.automata[i].step(q[i], e) is not None for i in self.having.get(e, ()) if i < self.n_plants)

    def disablers(self, q, e: str) -> list[str]:
        return [self.automata[i].name for i in self.having.get(e, ()) if self.automata[i].step(q[i], e) is None]

    def level(self, st: SimState, e: str) -> Level:
        """Priority level of event ``e`` in state ``st`` (thesis 6.3.4)."""
        if not self.kind[e]:
            return Level.UNCONTROLLABLE if self.plant_enabled(st.q, e) else Level.DISABLED
        if not self.enabled(st.q, e):
            return Level.DISABLED
        if st.goal is not None:
            return Level.AVOID
        mode = self._mode[st.mode]
        stage = mode.stages[st.stage]
        r = self.ref(st.cursor) if mode.follows_plan else None
        mvars = self.manager_variables(st)
        for rule in stage.rules:
            hit = False
            for p in rule.events:
                if p == NEXT:
                    if r is not None and r[1] and r[0] == e:
                        hit = True
                elif fnmatch.fnmatchcase(e, p):
                    hit = True
            if hit and (rule.guard is None or self.holds(rule.guard, st.q, mvars)):
                return rule.level
        return self.policy.default

    def select(self, st: SimState) -> list[str]:
        """The controllable events the manager may issue now."""
        if st.goal is not None:
            return []
        return [e for e in self.controllable if self.level(st, e) is Level.SELECT]

    # -- one step -----------------------------------------------------------------------

    def step(self, st: SimState, e: str) -> SimState:
        """Apply event ``e`` (already known to be possible): automata first, then plan and mode."""
        q = list(st.q)
        for i in self.having.get(e, ()):
            t = self.automata[i].step(q[i], e)
            if t is None:
                raise ModelError(f"'{e}' is not possible in {self.automata[i].name}")
            q[i] = t
        return self._manager_step(st, tuple(q), e)

    def _enter(self, st: SimState, name: str, q) -> SimState:
        cur = self._mode[st.mode]
        new = self._mode[name]
        if cur.follows_plan:
            r = self.ref(st.cursor)
            task, cursor = (r[2] if r else None), st.cursor
        else:
            task, cursor = st.saved_task, st.saved_cursor
        if new.then is Then.GOAL:
            task, cursor = None, None
        elif new.then is Then.RESUME:
            cursor = None
        else:
            task = None
        return self._settle(SimState(q, name, 0, None, task, cursor), q)

    def _next_stage(self, st: SimState) -> SimState:
        mode = self._mode[st.mode]
        if st.stage + 1 < len(mode.stages):
            return SimState(st.q, st.mode, st.stage + 1, None, st.saved_task, st.saved_cursor)
        if mode.then is Then.GOAL:
            return SimState(st.q, st.mode, 0, None, None, None, goal=mode.name)
        if mode.then is Then.RESUME:
            return SimState(st.q, self._plan_mode, 0, ("restart", st.saved_task, 0))
        if st.saved_cursor is None:
            return SimState(st.q, self._plan_mode, 0, None, goal="plan")
        return SimState(st.q, self._plan_mode, 0, st.saved_cursor)

    def _settle(self, st: SimState, q) -> SimState:
        for _ in range(64):
            if st.goal is not None:
                return st
            mode = self._mode[st.mode]
            if mode.follows_plan:
                return st if st.cursor is not None else SimState(q, st.mode, 0, None, goal="plan")
            alts = mode.stages[st.stage].until
            if any(not u.events and u.when and self.holds(u.when, q, self.manager_variables(st)) for u in alts):
                st = self._next_stage(st)
                continue
            return st
        raise ModelError("policy stage conditions cycle")

    def _manager_step(self, st: SimState, q, e: str) -> SimState:
        if st.goal is not None:
            return SimState(q, st.mode, st.stage, st.cursor, st.saved_task, st.saved_cursor, st.goal)
        before = self.manager_variables(st)
        mode = self._mode[st.mode]
        cur = SimState(q, st.mode, st.stage, st.cursor, st.saved_task, st.saved_cursor)
        if mode.follows_plan:
            r = self.ref(st.cursor)
            if r is not None and r[0] == e:
                nc = self.after(st.cursor)
                if nc is None:
                    return SimState(q, st.mode, 0, None, goal="plan")
                cur = SimState(q, st.mode, 0, nc)
        # triggers: highest precedence first, only at or above the current mode
        for m in sorted(self.policy.modes, key=lambda m: -m.precedence):
            if m.precedence < mode.precedence:
                break
            for trig in m.triggers:
                if any(fnmatch.fnmatchcase(e, p) for p in trig.events):
                    if trig.guard is None or self.holds(trig.guard, q, before):
                        return self._enter(cur, m.name, q)
        if not mode.follows_plan:
            for u in mode.stages[cur.stage].until:
                if u.events and any(fnmatch.fnmatchcase(e, p) for p in u.events):
                    if u.when is None or self.holds(u.when, q, self.manager_variables(cur)):
                        return self._settle(self._next_stage(cur), q)
            return self._settle(cur, q)
        return cur

    # -- the free semantics (for confirmations) -------------------------------------------

    def successors(self, st: SimState, allowed: frozenset | None = None):
        """Every ``(event, issuer, state)`` of the check semantics (``allowed``: uncontrollable events admitted)."""
        if st.goal is not None:
            return []
        out = []
        for e in self.select(st):
            if self.enabled(st.q, e):
                out.append((e, "manager", self.step(st, e)))
        for e in self.uncontrollable:
            if allowed is not None and e not in allowed:
                continue
            if self.plant_enabled(st.q, e):
                if not self.enabled(st.q, e):
                    raise ModelError(f"supervisor {', '.join(self.disablers(st.q, e))} disables uncontrollable '{e}'")
                out.append((e, "environment", self.step(st, e)))
        return out

    def search(self, start: SimState, goal, allowed: frozenset | None, *, max_states: int = 400_000):
        """Depth-first search for a state satisfying ``goal(state)``.

        Returns True (found), False (not reachable) or None (more than ``max_states``).
        """
        seen = {start}
        stack = [start]
        while stack:
            s = stack.pop()
            if goal(s):
                return True
            for _e, _i, t in self.successors(s, allowed):
                if t not in seen:
                    if len(seen) >= max_states:
                        return None
                    seen.add(t)
                    stack.append(t)
        return False

    # -- replay and confirmation ----------------------------------------------------------

    def replay_steps(self, steps: Sequence[Mapping], initial: Mapping[str, str] | None = None):
        """Execute recorded steps (dicts with event, issuer and states) and return the states visited.

        Each step needs ``event`` and ``issuer``; if it has ``states`` (every
        component) or ``changed`` (the components that changed), those are
        compared with the simulation.  Raises :class:`~verifier.errors.ReplayError` on the first
        discrepancy.
        """
        st = self.initial()
        if initial is not None:
            now = self._fields(st)
            for k, v in initial.items():
                if k in now and now[k] != v:
                    raise ReplayError(f"initial state: {k} is '{now[k]}', trace says '{v}'")
        visited = [st]
        for i, step in enumerate(steps, 1):
            e, who = step["event"], step.get("issuer")
            if e not in self.kind:
                raise ReplayError(f"step {i}: unknown event '{e}'")
            ctrl = self.kind[e]
            if who is not None and who != ("manager" if ctrl else "environment"):
                raise ReplayError(f"step {i} '{e}': issued by {who}, but it is {'controllable' if ctrl else 'uncontrollable'}")
            if ctrl:
                if not self.enabled(st.q, e):
                    raise ReplayError(f"step {i} '{e}': disabled by {', '.join(self.disablers(st.q, e))}")
                lev = self.level(st, e)
                if lev is not Level.SELECT:
                    raise ReplayError(f"step {i} '{e}': the manager does not select it (level {lev.name.lower()} in mode "
                                     f"{st.mode}, stage {st.stage + 1})")
            else:
                if st.goal is not None:
                    raise ReplayError(f"step {i} '{e}': the mission is over (goal {st.goal})")
                if not self.plant_enabled(st.q, e):
                    raise ReplayError(f"step {i} '{e}': not possible in the plants")
            before = self._fields(st)
            nxt = self.step(st, e)
            after = self._fields(nxt)
            if "states" in step:
                for k, v in step["states"].items():
                    if after.get(k) != v:
                        raise ReplayError(f"step {i} '{e}': {k} is '{after.get(k)}', trace says '{v}'")
            elif "changed" in step:
                moved = {k: v for k, v in after.items() if before[k] != v}
                if moved != dict(step["changed"]):
                    diff = {k: (moved.get(k), step['changed'].get(k)) for k in set(moved) | set(step["changed"])
                            if moved.get(k) != step["changed"].get(k)}
                    raise ReplayError(f"step {i} '{e}': changes differ (simulated, recorded): {diff}")
            st = nxt
            visited.append(st)
        return visited

    def _fields(self, st: SimState) -> dict[str, str]:
        d = self.names_of(st)
        d.update(zip(MANAGER_FIELDS, self.manager_fields(st)))
        return d

    def confirm(self, steps: Sequence[Mapping], claim: Mapping[str, Any], *, initial=None,
                max_states: int = 400_000) -> Confirmation:
        """Replay ``steps`` and confirm ``claim`` at their end (see the module docstring)."""
        try:
            visited = self.replay_steps(steps, initial)
        except (ReplayError, ModelError) as exc:
            return Confirmation(False, f"trace does not replay: {exc}")
        final = visited[-1]
        kind = claim.get("kind")
        allowed = self._allowed(claim)
        start_restricted = claim.get("restricted_from")
        if allowed is not None and start_restricted is not None:
            for k, step in enumerate(steps):
                if k >= start_restricted and not self.kind[step["event"]] and step["event"] not in allowed:
                    return Confirmation(False, f"step {k + 1} '{step['event']}' is outside the environment assumption")
        goal_text = claim.get("goal")
        if kind in ("blocking", "unreachable", "cycle", "reached") and not goal_text:
            return Confirmation(False, "the claim names no goal")

        def is_goal(s: SimState) -> bool:
            return self.holds(goal_text, s.q, self.manager_variables(s))

        if kind == "blocking":
            if is_goal(final):
                return Confirmation(False, "the final state is a goal")
            r = self.search(final, is_goal, allowed, max_states=max_states)
            if r is None:
                return Confirmation(False, f"not confirmed: more than {max_states:,} states to search")
            return Confirmation(not r, "confirmed: no goal reachable" if not r else "a goal is reachable")
        if kind == "reached":  # a witness: the goal holds at its end
            ok = is_goal(final)
            return Confirmation(ok, "confirmed: the goal holds at the end of the witness" if ok
                                else "the goal is false at the end of the witness")
        if kind == "unreachable":
            r = self.search(self.initial(), is_goal, allowed, max_states=max_states)
            if r is None:
                return Confirmation(False, f"not confirmed: more than {max_states:,} states to search")
            return Confirmation(not r, "confirmed: the goal is unreachable" if not r else "the goal is reachable")
        if kind == "cycle":
            k = int(claim.get("loop_start", -1))
            if not (0 <= k < len(steps)):
                return Confirmation(False, "the cycle has no start")
            if visited[k] != final:
                return Confirmation(False, "the loop does not return to its first state")
            loop = steps[k:]
            if not any(self.kind[s["event"]] for s in loop):
                return Confirmation(False, "the loop has no manager event")
            if any(is_goal(s) for s in visited[k:]):
                return Confirmation(False, "the loop passes through a goal")
            return Confirmation(True, "confirmed: a cycle with a manager event outside the goal")
        if kind == "stall":
            mode = self._mode[final.mode]
            r = self.ref(final.cursor) if mode.follows_plan and final.goal is None else None
            if r is None or not r[1]:
                return Confirmation(False, "the plan's next event is not a controllable one in the plan mode")
            if r[0] != claim.get("event"):
                return Confirmation(False, f"the next event is '{r[0]}', not '{claim.get('event')}'")
            dis = self.disablers(final.q, r[0])
            comp = claim.get("component")
            if comp not in dis:
                return Confirmation(False, f"'{comp}' does not disable '{r[0]}' (disablers: {dis})")
            i = self.names.index(comp)
            if self.automata[i].states[final.q[i]] != claim.get("state"):
                return Confirmation(False, f"'{comp}' is in '{self.automata[i].states[final.q[i]]}'")
            waits = claim.get("wait_for", ())
            if any(fnmatch.fnmatchcase(comp, p) for p in waits):
                return Confirmation(False, f"'{comp}' is one of the automata waited for")
            return Confirmation(True, f"confirmed: '{r[0]}' disabled by {', '.join(dis)}")
        if kind == "invariant":
            ok = self.holds(claim["predicate"], final.q, self.manager_variables(final))
            return Confirmation(not ok, "confirmed: the predicate is false" if not ok else "the predicate holds")
        return Confirmation(False, f"unknown claim '{kind}'")

    def _allowed(self, claim) -> frozenset | None:
        if "allowed" in claim and claim["allowed"] is not None:
            return frozenset(claim["allowed"])
        return None

    # -- runs (Table 6.2) ------------------------------------------------------------------

    def vehicle_events(self, st: SimState) -> list[str]:
        """The events the vehicle can produce by itself now (:attr:`answers` the plants and the environment allow)."""
        if st.goal is not None:
            return []
        return [e for e in self.answers if self.plant_enabled(st.q, e)]

    def vehicle(self, st: SimState, rng: random.Random | None = None) -> str | None:
        """The event the vehicle produces when the manager waits (None: nothing happens).

        With a vehicle environment the answer is forced (a descent at the
        surface reads ``in_h2o``, under water it ends, ...); in the free
        environment several may be possible: ``rng`` chooses (default the first).
        """
        cands = self.vehicle_events(st)
        if not cands:
            return None
        return rng.choice(cands) if rng is not None and len(cands) > 1 else cands[0]

    def payload_on(self, st: SimState) -> list[str]:
        """The payload sensors switched on (``G_s == On``)."""
        nm = self.names_of(st)
        return [f"G_{s}" for s in self.sensors if nm.get(f"G_{s}") == "On"]

    def check_plan(self) -> dict:
        """Table 6.2 line 6: the plan's events in order, the depth readings in between as the environment allows.

        In the vehicle environment (its automata among the plants) a reading
        happens only where the vehicle produces it; in the free one at any time.
        """
        from .feasibility import check_plan

        free = {e: "true" for e in ("in_h2o", "out_h2o") if e in self.kind}
        r = check_plan(self.automata, [e for e, _c, _t in self.main], environment=(free, {}))
        if r.feasible:
            return {"feasible": True, "events": len(self.main)}
        return {"feasible": False, "step": r.step, "event": r.event, "task": self.tasks[self.main[r.step - 1][2]].label,
                "disabled_by": dict(r.blocked[0].disablers) if r.blocked else {}}

    def run(self, actions: Sequence[Any] = (), *, seed: int = 0, max_steps: int = 5000,
            faults: Sequence[str] = (), rate: float = 0.0, max_faults: int = 0, interleave: float = 0.0) -> SimRun:
        """One run of the control loop (see the module docstring).

        Parameters
        ----------
        actions : sequence of verifier.mission.scenario.ScenarioAction
            Scripted events and replanning.
        seed : int
            Seed of the tie-breaking (and fault) random generator.
        max_steps : int
        faults, rate, max_faults
            Random fault injection: before each choice, with probability
            ``rate``, one of ``faults`` that the plants allow is queued, at most
            ``max_faults`` times.
        interleave : float
            Probability that, before the manager's choice, the vehicle produces
            one of its events (a reading, a maneuver's end) although the manager
            has a command to issue: the race between the vehicle and the
            manager that the checks cover (0: Table 6.2's order, the vehicle
            acts only when the manager waits).

        The run's ``violations`` list the end-of-mission invariants that fail
        at its goal (a payload sensor still on).
        """
        rng = random.Random(seed)
        st = self.initial()
        queue: deque[str] = deque()
        log: list[SimStep] = []
        fired = [False] * len(actions)
        counts: dict[str, int] = {}
        ended: list[int] = []
        modes = [st.mode]
        replans = []
        injected: list[str] = []
        plan_check = self.check_plan()
        original = (self.tasks, self.main)

        def record(e, who, new, note=""):
            v = self.manager_variables(new)
            label = self.tasks[int(v["task"])].label if v["task"] != "none" else "none"
            log.append(SimStep(len(log) + 1, e, who, new.mode, self._mode[new.mode].stages[new.stage].name,
                               label, v["next"], new.goal, note))
            if new.mode != modes[-1]:
                modes.append(new.mode)

        def apply(e, who, note=""):
            nonlocal st
            old = st
            r = self.ref(old.cursor) if self._mode[old.mode].follows_plan else None
            st = self.step(st, e)
            counts[e] = counts.get(e, 0) + 1
            started = ended_task = None
            if r is not None and r[0] == e:
                if e.startswith("st_"):
                    started = r[2]
                elif e.startswith("end_"):
                    ended_task = r[2]
                    tk = self.tasks[r[2]]
                    if tk.kind.value == "phase" and not any(
                            x.kind.value == "phase" and x.phase == tk.phase for x in self.tasks[r[2] + 1:]):
                        ended.append(tk.phase)
            record(e, who, st, note)
            for k, act in enumerate(actions):
                if fired[k] or not act.fires(e, counts, started, ended_task, len(log), self.tasks):
                    continue
                fired[k] = True
                queue.extend(act.events)
                if act.replan is not None:
                    if not self._mode[st.mode].follows_plan or st.goal is not None:
                        replans.append({"skipped": f"not in the plan mode (mode {st.mode})"})
                        continue
                    replans.append(self._replan(act.replan, ended_task, ended))
                    st = SimState(st.q, st.mode, 0, ("main", 0)) if self.main else \
                        SimState(st.q, st.mode, 0, None, goal="plan")

        try:
            outcome, reason = "limit", f"more than {max_steps} steps"
            while len(log) < max_steps:
                if st.goal is not None:
                    outcome, reason = st.goal, ""
                    break
                while queue and st.goal is None:
                    e = queue.popleft()
                    if not self.plant_enabled(st.q, e):
                        log.append(SimStep(len(log) + 1, e, "environment", st.mode, "", "", "",
                                           None, "ignored: not possible in the plants"))
                        continue
                    apply(e, "environment", "scripted" if e not in injected else "fault")
                if st.goal is not None:
                    continue
                if faults and len(injected) < max_faults and rng.random() < rate:
                    possible = [f for f in faults if self.plant_enabled(st.q, f)]
                    if possible:
                        f = rng.choice(possible)
                        injected.append(f)
                        apply(f, "environment", "fault")
                        continue
                if interleave and rng.random() < interleave:
                    e = self.vehicle(st, rng)
                    if e is not None:
                        apply(e, "environment", "vehicle (interleaved)")
                        continue
                cands = self.select(st)
                if cands:
                    apply(rng.choice(sorted(cands)) if len(cands) > 1 else cands[0], "manager")
                    continue
                e = self.vehicle(st, rng)
                if e is not None:
                    apply(e, "environment", "vehicle")
                    continue
                r = self.ref(st.cursor) if self._mode[st.mode].follows_plan else None
                waiting = f"waiting for '{r[0]}'" if r else "nothing to issue"
                if r and r[1]:
                    waiting += f" (disabled by {', '.join(self.disablers(st.q, r[0]))})"
                outcome, reason = "blocked", f"mode {st.mode}, stage {st.stage + 1}: {waiting}"
                break
            else:
                if st.goal is not None:
                    outcome, reason = st.goal, ""
        finally:
            self.tasks, self.main = original
        violations = ()
        if st.goal is not None:
            on = self.payload_on(st)
            if on:
                violations = (f"goal {st.goal} with the payload on: {', '.join(f'{a}=On' for a in on)}",)
        return SimRun(outcome, tuple(log), reason, tuple(ended), tuple(modes), plan_check, tuple(replans), seed,
                      tuple(injected), violations)

    def _replan(self, spec: Mapping, task_index, phases_done) -> dict:
        from .planner import Resume, load_consumption, replan, Consumption
        from .plan_events import initial_payload, plan_tasks

        if self.mission is None:
            raise ModelError("replanning needs the mission")
        task = self.tasks[task_index] if task_index is not None else None
        if task is None or task.phase is None:
            resume = Resume()
        else:
            ph = self.mission.phase(task.phase)
            if task.number is not None and task.number < len(ph.tasks):
                resume = Resume(task.phase, task.number + 1)
            elif task.number is None:
                resume = Resume(task.phase, 1)
            else:
                resume = Resume(task.phase)
        cons = load_consumption(spec["consumption"]) if spec.get("consumption") else Consumption()
        done = tuple(p for p in phases_done if p != resume.phase)
        r = replan(self.mission, resume, float(spec["battery"]), cons, done=done)
        tasks = plan_tasks(self.mission, r.order, resume=resume)
        pay = initial_payload(self.mission, resume)
        self.set_plan(tasks, [s for s in SENSOR_ORDER if getattr(pay, s)])
        return {"at": str(resume), "battery": float(spec["battery"]), "order": list(r.order),
                "dropped": list(r.dropped), "feasible": r.feasible}

    # -- campaigns -----------------------------------------------------------------------

    def campaign(self, runs: int, *, seed: int = 0, faults: Sequence[str] | None = None, rate: float = 0.05,
                 max_faults: int = 2, max_steps: int = 5000, interleave: float = 0.0, first: int = 0) -> Campaign:
        """``runs`` seeded random runs; counts per outcome and every failed run grouped by cause.

        ``faults`` (default :attr:`disturbances`: every uncontrollable event the
        vehicle does not produce by itself, obstacles included) are injected
        with probability ``rate`` per loop iteration, at most ``max_faults`` per
        run; ``interleave`` lets the vehicle's own events race the manager's
        commands (:meth:`run`).

        Run ``k`` (``first <= k < first + runs``) is seeded ``seed + k``, so a
        campaign cut into parts of consecutive runs (``first`` = the part's
        first run) and put together again by :meth:`Campaign.merge` is the
        campaign run in one piece (:mod:`verifier.cluster` runs the parts on
        workers).
        """
        faults = tuple(self.disturbances if faults is None else faults)
        outcomes: dict[str, int] = {}
        blocked = None
        blocked_i = None
        causes: dict[str, dict] = {}
        violated = 0
        for k in range(first, first + runs):
            r = self.run(seed=seed + k, faults=faults, rate=rate, max_faults=max_faults, max_steps=max_steps,
                         interleave=interleave)
            outcomes[r.outcome] = outcomes.get(r.outcome, 0) + 1
            if blocked is None and r.outcome in ("blocked", "limit"):
                blocked, blocked_i = r, k
            violated += bool(r.violations)
            cause = r.cause
            if cause is not None:
                c = causes.get(cause)
                if c is None:
                    c = causes[cause] = {"cause": cause, "runs": 0, "first_run": k, "seed": r.seed,
                                         "faults": list(r.faults), "length": len(r.steps), "outcome": r.outcome}
                c["runs"] += 1
        ordered = tuple(sorted(causes.values(), key=lambda c: (-c["runs"], c["first_run"])))
        return Campaign(runs, seed, outcomes, blocked, blocked_i, faults, rate, max_faults, ordered, interleave, violated)


def build_simulator(model_path, policy_path, mission_path, *, order=None, nominal=DEFAULT_NOMINAL,
                    policy: Policy | None = None, environment: str | None = None) -> Simulator:
    """A :class:`Simulator` for a model file, a policy file and a mission file (optimal order by default).

    ``environment``: ``free``, ``vehicle`` (the model's ``vehicle.wmod``) or an
    environment model's path (:func:`verifier.mission.environment.load_environment`);
    default: the vehicle model when the model has one beside it, else free.
    """
    from ..formats.mission import read_mission
    from ..formats.text import exists
    from ..paths import display_path
    from .environment import FREE, VEHICLE, VEHICLE_FILE, check_environment, load_environment
    from .plan_events import plan_tasks
    from .planner import plan
    from ..formats.wmod import read_wmod

    model = read_wmod(model_path)
    mission = read_mission(mission_path)
    pol = policy if policy is not None else load_policy(policy_path)
    order = tuple(order) if order else plan(mission).order
    tasks = plan_tasks(mission, order)
    if environment is None:
        environment = VEHICLE if exists(resolved(Path(model_path).parent / VEHICLE_FILE)) else FREE
    env = load_environment(environment, model_path, display=display_path)
    check_environment(env, model.components)
    sim = Simulator(model.plants, model.specifications, pol, tasks, nominal=nominal, mission=mission,
                    environment=env.automata)
    sim.environment_name = env.describe()
    _check_names(sim, pol)
    return sim


def _check_names(sim: Simulator, pol: Policy) -> None:
    from ..formats.policy import check_against

    mv = {"mode": tuple(m.name for m in pol.modes), "stage": tuple(str(i + 1) for i in range(8)),
          "task": ("none",) + tuple(str(i) for i in range(len(sim.tasks))),
          "maneuver": ("none", "md", "m", "mr", "mup"), "next": ("none",) + sim.all_events,
          "started": ("no", "yes"), "goal": ("none",) + pol.goals}
    check_against(pol, dict(sim.kind), {a.name: tuple(a.states) for a in sim.automata}, mv)
