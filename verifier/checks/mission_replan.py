"""Mission checks with the battery and the replanner inside the joint system (issue 16).

Design note
-----------
Kinds
    A mission check with a ``battery`` key runs on the joint system of
    :mod:`verifier.mission.replan` (battery levels of
    :mod:`verifier.mission.energy`, replanning at every phase end) instead of
    the fixed-plan one.  Keys: ``battery`` (initial charge, units of the
    consumption file), ``consumption`` (the consumption file, relative to the
    property file; required), ``resolution`` and ``tolerance`` (override the file's
    ``[energy]`` table), ``margin`` (``nominal`` or ``upper``: the figures the
    replanner plans with), ``replanning`` (``"false"``: battery only, the plan
    stays fixed), ``monitor`` (``"true"``: the vehicle's battery monitor raises
    ``wrn_btr`` as soon as the lower bound of the battery falls below the
    energy home plus the reserve plus the largest leg, and ``ctr_btr`` only once it
    falls below the energy home plus the reserve; without it both are faults
    like any other, unrelated to the charge).

    ============================  ===========================================================
    kind                          question on the joint system with battery and replanning
    ============================  ===========================================================
    ``energy-safe``               no reachable state, away from Recovery and before a goal, whose
                                  battery level may be below the energy to fly home from the
                                  farthest point of the current leg (upper figure) plus the reserve;
                                  no reachable exhausted battery
    ``replan-feasible``           every plan the replanner chooses (at a phase end) can be
                                  flown to its end from where it was chosen, with manager and
                                  nominal events and no further replan
    ``mission-reachable``         as without battery (the plan's end reachable, nominal events);
                                  a pass is a *witness*: the shortest path to a goal that the
                                  exact consumptions realise (none of the first 400: ``unknown``),
                                  replayed by the battery simulator (``details.witness_trace``,
                                  claim ``reached``); a fail writes a closure certificate (the
                                  region the allowed events reach, no goal in it)
    ``mission-nonblocking``       as without battery; an exhausted battery is a state without a goal
    ``mission-invariant``         as without battery, over every plan variant
    ``nominal-completion``        as without battery (``assume``, ``from``, ``goal``): under the
                                  assumption every run reaches a goal; an exhausted battery is a
                                  state without a goal, and a cycle with a manager event outside
                                  the goal fails (a charge lowers the counter, so only loops whose
                                  charges the rounding absorbs at the bottom of the battery, or
                                  loops without charges, close; either way the mission does not
                                  complete); blocking states are reported first, a cycle when
                                  there are none or none of their traces is realisable
    ``no-stall``                  as without battery (``via``, ``wait_for``), the plan's next
                                  event read in each state's plan variant; states with an
                                  exhausted battery issue nothing and are not stalls
    ============================  ===========================================================

    ``engine = "sat"``: ``energy-safe``, ``mission-invariant`` and
    ``mission-reachable`` run on the SAT encoding of
    :mod:`verifier.mission.energy_encoding`
    (:mod:`verifier.checks.mission_replan_sat`); ``replan-feasible``,
    ``mission-nonblocking`` and ``nominal-completion`` are not state
    properties and run on the explicit engine (``delegated``);
    ``no-stall`` with a battery on the SAT engine is an error saying "not
    implemented".

Evidence
    A failure carries the shortest trace with, at every step, the plan being
    flown, the battery cell and the whereabouts, and the list of replans (old
    plan, new plan, level).  The energy along it is re-checked *exactly*
    (:func:`verifier.mission.energy.realizable`): a trace that no choice of
    consumptions inside the tolerance realises is not a failure; the check is
    then ``unknown`` (refine the resolution).  The events are replayed against
    the automata one by one (every component's own transition function).  The
    reference simulator with the battery (:mod:`verifier.mission.energy_replay`:
    its own battery counter, whereabouts, monitor and replanner calls, its own
    exact charge interval) replays the trace and confirms the claim with its
    own search; ``replayed`` is that confirmation, and a refuted trace is an
    internal error.  A trace that is not realisable (``unknown``) is not
    replayed.
"""

from __future__ import annotations

import fnmatch
import time
from dataclasses import replace
from types import SimpleNamespace

import numpy as np

from ..errors import LimitReached, MissionError, ModelError
from ..formats.properties import CheckSpec
from ..mission.energy import EXHAUSTED, load_energy, realizable, realizable_steps
from ..mission.energy_replay import EnergySimulator
from ..mission.predicates import JointPredicate
from ..mission.replan import ReplanGraph, ReplanSystem, explore_replan, path_of, where_text
from ..mission.setup import (DEFAULT_GOAL, IncompleteExploration, allowed_events, nominal_events, option,
                             option_error, option_list, option_path, prepare, waiting_automata)
from ..model.model import Model
from ..result import ENUMERATED, Counterexample, Result, Step, Trace, Verdict
from .outcome import Context, Outcome
from .runners import limits_of

__all__ = ["REPLAN_KINDS", "uses_battery", "run_replan_check", "replan_system", "replay_battery", "battery_simulator",
           "battery_counterexample", "trace_row", "trace_components", "replan_setup", "battery_failure", "DELEGATED_KINDS",
           "SAT_BATTERY_KINDS", "witness_steps"]

REPLAN_KINDS = ("energy-safe", "replan-feasible", "mission-reachable", "mission-nonblocking", "mission-invariant",
                "nominal-completion", "no-stall")
#: The kinds with a battery the SAT engine decides itself (:mod:`verifier.checks.mission_replan_sat`).
SAT_BATTERY_KINDS = ("energy-safe", "mission-invariant", "mission-reachable")
#: Kinds with a battery that are not state properties: with ``engine = "sat"`` they run on the explicit engine.
DELEGATED_KINDS = ("replan-feasible", "mission-nonblocking", "nominal-completion")
SPURIOUS_NOTE = "not replayed: no choice of consumptions inside the tolerance realises the trace"

_CACHE: dict[tuple, tuple] = {}


def uses_battery(spec: CheckSpec) -> bool:
    """A check on the joint system with the battery (it has a ``battery`` key, or is a battery kind)."""
    return spec.options.get("battery") is not None or spec.kind in ("energy-safe", "replan-feasible")


def _float(spec, key, default=None):
    v = option(spec, key)
    if v is None:
        if default is None:
            raise option_error(spec, f"missing '{key}'")
        return default
    try:
        x = float(v)
    except ValueError:
        raise option_error(spec, f"'{key}' must be a number, got {v!r}") from None
    return x


def replan_setup(spec: CheckSpec, model: Model, ctx: Context, progress=None):
    """``(setup, build, key)``: the setup, a function building the check's (unexplored) :class:`ReplanSystem`,
    and the cache key of its exploration."""
    setup, _ = prepare(spec, model, limits_of(spec, ctx), progress, explore=False)
    cons = option_path(spec, "consumption")
    battery = _float(spec, "battery")
    res = option(spec, "resolution")
    tol = option(spec, "tolerance")
    margin = option(spec, "margin", "nominal", ("nominal", "upper"))
    replanning = option(spec, "replanning", "true", ("true", "false")) == "true"
    monitor = option(spec, "monitor", "false", ("true", "false")) == "true"
    order = setup.order  # the check's plan (optimal by default); the replanner acts at the phase ends
    try:
        energy = load_energy(cons, battery=battery, resolution=None if res is None else _float(spec, "resolution"),
                             tolerance=None if tol is None else _float(spec, "tolerance"))
    except MissionError as exc:
        raise option_error(spec, f"energy: {exc}") from None
    key = (id(setup), str(cons), energy, margin, replanning, order, monitor)
    lim = limits_of(spec, ctx)

    def build():
        return ReplanSystem(setup.mission, setup.policy, setup.cl, setup.cl, energy, margin=margin, order=order,
                            replanning=replanning, limits=replace(lim, max_states=None), monitor=monitor)

    return setup, build, key


def replan_system(spec: CheckSpec, model: Model, ctx: Context, progress=None):
    """The setup, the :class:`ReplanSystem` and its explored graph of a check (cached)."""
    setup, build, key = replan_setup(spec, model, ctx, progress)
    hit = _CACHE.get(key)
    if hit is not None and hit[0] is setup:
        return hit
    t0 = time.monotonic()
    lim = limits_of(spec, ctx)
    system = build()
    graph = explore_replan(system, limits=lim, progress=progress)
    if not graph.complete:
        raise IncompleteExploration(graph.stop_reason or "limit reached", graph.n_states, graph.n_transitions)
    seconds = round(time.monotonic() - t0, 3)
    while len(_CACHE) >= 2:
        _CACHE.pop(next(iter(_CACHE)))
    _CACHE[key] = (setup, system, graph, seconds)
    return _CACHE[key]


def run_replan_check(spec: CheckSpec, model: Model, ctx: Context, t0: float) -> Outcome:
    """Runner of the mission kinds with a battery (called by :func:`verifier.checks.mission.run_mission_check`)."""
    engine = ctx.engine or spec.options.get("engine", "explicit")
    delegated = None
    if engine == "sat":  # SAT_BATTERY_KINDS go to verifier.checks.mission_replan_sat (the dispatcher's choice)
        if spec.kind not in DELEGATED_KINDS:
            return Outcome(spec, None, error=f"'{spec.kind}' with a battery on the SAT engine: not implemented "
                                             "(use the explicit engine)")
        delegated = "not a safety property: explicit engine"
    try:
        setup, system, g, seconds = replan_system(spec, model, ctx, ctx.progress)
    except IncompleteExploration as inc:
        return Outcome(spec, Result(Verdict.UNKNOWN, inc.states, inc.transitions, time.monotonic() - t0,
                                    reason=f"joint exploration with battery stopped: {inc.reason}"))
    except LimitReached as exc:
        return Outcome(spec, Result(Verdict.UNKNOWN, 0, 0, time.monotonic() - t0, reason=str(exc)))
    nominal = nominal_events(spec, setup)
    out = _RUNNERS[spec.kind](spec, setup, system, g, nominal)
    r = out.result
    if r is not None:
        details = {"joint_states": g.n_states, "joint_transitions": g.n_transitions, "explore_seconds": seconds,
                   "closed_loop_states": setup.cl.n_states, "energy": system.describe(),
                   "replan_edges": int(g.replans().size), "exhausted_states": int(g.exhausted.sum()),
                   "environment": setup.environment.describe(), **r.details}
        from ..mission.replan_certificate import REPLAN_CERT_KINDS, REPLAN_FAIL_CERT_KINDS

        proof = ENUMERATED if r.verdict is Verdict.PASS else r.proof
        if spec.kind in REPLAN_FAIL_CERT_KINDS:  # a pass is a witness; a fail rests on the search
            proof = ENUMERATED if r.verdict is Verdict.FAIL else None
        proved = Verdict.FAIL if spec.kind in REPLAN_FAIL_CERT_KINDS else Verdict.PASS
        if (r.verdict is proved and out.error is None and ctx.certificate_dir is not None
                and spec.kind in REPLAN_CERT_KINDS + REPLAN_FAIL_CERT_KINDS):
            try:
                proof = replace(ENUMERATED, certificate=_write_certificate(spec, setup, system, g, nominal,
                                                                           ctx.certificate_dir))
            except MissionError as exc:  # the simulator does not produce a state of the search: an engine bug
                return Outcome(spec, replace(r, seconds=time.monotonic() - t0, details=details),
                               error=f"internal error: no certificate: {exc}")
        if delegated:
            details["requested_engine"] = engine
        out = replace(out, result=replace(r, seconds=time.monotonic() - t0, engine="explicit", method="bfs",
                                          depth=max(len(g.layer_starts) - 2, 0), details=details, proof=proof,
                                          delegated=delegated))
    return out


def _write_certificate(spec, setup, system, g, nominal, folder) -> str:
    """Write the certificate of a pass with a battery (:mod:`verifier.mission.replan_certificate`); its path."""
    from pathlib import Path

    from ..mission.generic_certificate import goal_ranks
    from ..mission.replan_certificate import replan_certificate
    from ..paths import safe_filename
    from ..sat.certificate import write_certificate

    es = battery_simulator(setup, system, nominal)
    kw = {}
    if spec.kind == "mission-invariant":
        text = spec.options.get("predicate")
        kw["predicate"] = text[0] if isinstance(text, list) else text
    elif spec.kind == "replan-feasible":
        allowed, names = allowed_events(spec, setup, "nominal", nominal)
        goal = _plan_goal(system, g)
        rank = np.full(g.n_states, -1, dtype=np.int64)
        for k in np.unique(g.state_k).tolist():
            within = g.state_k == k
            rk = goal_ranks(g, goal & within, allowed, within)
            rank[within] = rk[within]
        kw.update(allowed=names, rank=rank)
    elif spec.kind in ("mission-nonblocking", "nominal-completion", "no-stall"):
        kw.update(_live_certificate_args(spec, setup, system, g, nominal))
    elif spec.kind == "mission-reachable":  # the goal proved unreachable: false in the region the allowed events reach
        via = option(spec, "via", "nominal", ("nominal", "any"))
        allowed, _ = allowed_events(spec, setup, via, nominal)
        text, _gm = _goal_mask(spec, system, g, "goal == plan")
        kw.update(predicate=text, region=g.bfs(np.array([0]), allowed).seen, joint_extra={"via": via})
    cert = replan_certificate(spec, setup, system, g, es, nominal=nominal, **kw)
    Path(folder).mkdir(parents=True, exist_ok=True)
    return str(write_certificate(Path(folder) / f"{safe_filename(spec.name)}.cert.json", cert))


def _live_certificate_args(spec, setup, system, g, nominal) -> dict:
    """What the certificate of a liveness or no-stall pass needs: the region the check read, its goal and allowed
    events (the ranks and order are computed on the simulator's states) and the options the checker reads."""
    if spec.kind == "nominal-completion":
        env = option_list(spec, "assume", nominal)
        allowed = setup.cl.controllable | setup.event_mask(env)
        start = option(spec, "from", "initial", ("initial", "reachable"))
        region = g.bfs(np.array([0]), allowed).seen if start == "initial" else None
        text, gm = _goal_mask(spec, system, g, DEFAULT_GOAL)
        return {"predicate": text, "region": region, "live": {"goal": gm, "allowed": allowed, "order": True},
                "joint_extra": {"via": None, "assume": list(env), "from": start}}
    if spec.kind == "mission-nonblocking":
        via = option(spec, "via", "nominal", ("nominal", "any"))
        allowed, _ = allowed_events(spec, setup, via, nominal)
        text, gm = _goal_mask(spec, system, g, DEFAULT_GOAL)
        return {"predicate": text, "live": {"goal": gm, "allowed": allowed}, "joint_extra": {"via": via}}
    via = option(spec, "via", "any", ("nominal", "any"))  # no-stall
    region = None
    if via != "any":
        region = g.bfs(np.array([0]), allowed_events(spec, setup, via, nominal)[0]).seen
    return {"region": region, "joint_extra": {"via": via, "wait_for": list(waiting_automata(spec, setup)[0])}}


# ------------------------------------------------------------------ evidence


def _steps(system: ReplanSystem, g: ReplanGraph, path):
    """Per step: (predicted energy charged, level after), and the replans, for ``path`` from state 0."""
    names = system.cl.event_names
    prev = 0
    charges, replans = [], []
    for i, (e, s) in enumerate(path):
        v = system.variants[int(g.state_k[prev])]
        en = float(v.energy[int(g.state_m[prev]), e, int(g.state_w[prev])])
        charges.append((en if en > 0 else None, int(g.state_l[s]), int(g.state_u[s])))
        if g.state_k[s] != g.state_k[prev]:
            r = system.energy.resolution
            replans.append({"step": i + 1, "event": names[e], "old": list(v.order),
                            "new": list(system.variants[int(g.state_k[s])].order),
                            "battery": [int(g.state_l[s]) * r, int(g.state_u[s]) * r]})
        prev = s
    return charges, replans


def _automata_replay(cl, events) -> str | None:
    """Replay ``events`` on every component's own transition function; None if fine, else why not."""
    comps = cl.components
    state = [a.initial for a in comps]
    for i, e in enumerate(events, 1):
        for j, a in enumerate(comps):
            if a.has_event(e):
                q = a.step(state[j], e)
                if q is None:
                    return f"step {i}: '{e}' is disabled by {a.name} in {a.states[state[j]]}"
                state[j] = q
    return None


def trace_components(system: ReplanSystem) -> tuple[str, ...]:
    """The columns of a trace with the battery: every automaton, the mode, the plan, the battery, the whereabouts."""
    return system.cl.names + ("manager.mode", "manager.plan", "battery", "whereabouts")


def trace_row(system: ReplanSystem, g: ReplanGraph, x: int) -> tuple[str, ...]:
    """Joint state ``x`` as a trace row (:func:`trace_components`)."""
    v = system.variants[int(g.state_k[x])]
    lev, up = int(g.state_l[x]), int(g.state_u[x])
    r = system.energy.resolution
    bat = "exhausted" if lev == EXHAUSTED else f"[{lev * r:g}, {up * r:g}]"
    return system.cl.state_names(int(g.state_cl[x])) + (
        v.manager.variables_of(int(g.state_m[x]))["mode"], v.label(), bat, where_text(system, v, int(g.state_w[x])))


def battery_counterexample(kind, setup, system: ReplanSystem, g: ReplanGraph, s: int, message: str, claim: dict,
                           path=None):
    """The trace to joint state ``s`` (its shortest one, or ``path``) with its claim and exact re-checks.

    Returns
    -------
    (Counterexample, exact interval or None, None or why the automata refuse it)
    """
    path = path_of(g, s) if path is None else path
    names = system.cl.event_names
    steps = tuple(Step(names[e], trace_row(system, g, t), "manager" if system.cl.controllable[e] else "environment")
                  for e, t in path)
    trace = Trace(trace_components(system), trace_row(system, g, 0), steps)
    charges, replans = _steps(system, g, path)
    exact = realizable(system.energy, charges)
    bad = _automata_replay(system.cl, [names[e] for e, _ in path])
    extra = {"replans": replans, "energy_exact": None if exact is None else [round(exact[0], 6), round(exact[1], 6)],
             "automata_replay": bad or "ok", "claim": claim, "files": dict(setup.files)}
    return Counterexample(kind, trace, None, None, None, message, extra), exact, bad


#: Failing states (in breadth-first order) whose traces are re-checked exactly before giving up.
CANDIDATES = 400


def _fail(spec, setup, system, g, ids, states, transitions, kind, message, reason, claim, details, need=None,
          nominal=(), paths=None):
    """The outcome of a failure: the shortest trace among the first failing states ``ids`` that is realisable.

    ``paths`` (state -> path, default the shortest one in the whole graph) gives the trace of a state.
    """
    ids = np.asarray(ids, dtype=np.int64)[:CANDIDATES]
    tried = 0
    for s in ids.tolist():
        tried += 1
        msg = message(s) if callable(message) else message
        cex, exact, bad = battery_counterexample(kind, setup, system, g, s, msg, claim,
                                                 None if paths is None else paths(s))
        nd = None if need is None else float(need[s])
        if bad is not None or (exact is not None and (nd is None or exact[0] < nd)):
            break
        if need is not None:  # energy: a prefix of the trace may hold a real violation
            path = path_of(g, s)
            ivs = realizable_steps(system.energy, _steps(system, g, path)[0])
            goal = g.is_goal
            hit = next((i for i, ((_, x), iv) in enumerate(zip(path, ivs))
                        if iv is not None and not goal[x] and iv[0] < need[x]), None)
            if hit is not None:
                s = int(path[hit][1])
                nd = float(need[s])
                cex, exact, bad = battery_counterexample(kind, setup, system, g, s, message(s) if callable(message) else message,
                                                  claim, path[:hit + 1])
                break
    details = {**details, "traces_rechecked": tried}
    if bad is not None:
        return Outcome(spec, Result(Verdict.FAIL, states, transitions, counterexample=cex, reason=reason,
                                    details=details),
                       error=f"internal error: the counterexample does not replay on the automata ({bad})")
    spurious = exact is None or (nd is not None and not exact[0] < nd)
    if spurious:
        return Outcome(spec, Result(Verdict.UNKNOWN, states, transitions, counterexample=cex, details=details,
                                    reason=f"{reason}; but none of the {tried} traces re-checked is realisable with "
                                           "the exact consumptions (abstraction at resolution "
                                           f"{system.energy.resolution}): refine the resolution"),
                       replay_message=SPURIOUS_NOTE)
    result = Result(Verdict.FAIL, states, transitions, counterexample=cex, reason=reason, details=details)
    if not getattr(setup, "replay", True):
        return Outcome(spec, result)
    ok, msg = replay_battery(setup, system, cex, nominal)
    if not ok:
        return Outcome(spec, result, error=f"internal error: the reference simulator refuted the counterexample ({msg})",
                       replayed=False, replay_message=msg)
    return Outcome(spec, result, replayed=True, replay_message=msg)


def battery_failure(spec, setup, system, g, ids, states, transitions, kind, message, reason, claim, details,
                    need=None, nominal=(), paths=None) -> Outcome:
    """The outcome of a failure with a battery (exact re-check, automata and simulator replay); see :func:`_fail`.

    The SAT engine (:mod:`verifier.checks.mission_replan_sat`) calls it with the graph of its decoded run.
    """
    return _fail(spec, setup, system, g, ids, states, transitions, kind, message, reason, claim, details, need=need,
                 nominal=nominal, paths=paths)


def battery_simulator(setup, system: ReplanSystem, nominal) -> EnergySimulator:
    """The reference simulator with the battery for ``system`` (the check's figures, not its tables)."""
    e = system.energy
    return EnergySimulator(setup.simulator(nominal), setup.mission, system.initial_order, battery=e.battery,
                           resolution=e.resolution, tolerance=e.tolerance, consumption=e.consumption,
                           margin=system.margin, replanning=system.replanning, monitor=system.monitor)


def replay_battery(setup, system: ReplanSystem, cex: Counterexample, nominal) -> tuple[bool, str]:
    """Replay ``cex`` on the reference simulator with the battery and confirm its claim: ``(ok, message)``."""
    tr = cex.trace
    steps = [{"event": s.event, "issuer": s.issuer, "states": dict(zip(tr.components, s.states))} for s in tr.steps]
    sim = battery_simulator(setup, system, nominal)
    conf = sim.confirm(steps, cex.extra["claim"], initial=dict(zip(tr.components, tr.initial)))
    return conf.ok, conf.message


# ------------------------------------------------------------------ kinds


def _need_levels(system: ReplanSystem, g: ReplanGraph):
    """Per state: the energy need (upper figure of the return + reserve) and the least safe level.

    The table is :func:`verifier.mission.energy_encoding.need_levels` (the SAT engine's too).
    """
    from ..mission.energy_encoding import need_levels

    need = np.zeros(g.n_states)
    safe = np.zeros(g.n_states, dtype=np.int64)
    for v in system.variants:
        sel = g.state_k == v.index
        if not sel.any():
            continue
        nd, sf = need_levels(system, v)
        need[sel] = nd[g.state_w[sel]]
        safe[sel] = sf[g.state_w[sel]]
    return need, safe


def _energy_safe(spec, setup, system, g, nominal) -> Outcome:
    need, safe = _need_levels(system, g)
    goal = g.is_goal
    low = (~goal & (g.state_l < safe)) | g.exhausted
    n = int(low.sum())
    details = {"unsafe_states": n}
    if not n:
        return Outcome(spec, Result(Verdict.PASS, g.n_states, g.n_transitions, details=details))

    def msg(s):
        r = system.energy.resolution
        if g.state_l[s] == EXHAUSTED:
            return "the battery may be exhausted here"
        return (f"the battery may be as low as {int(g.state_l[s]) * r:g} (at most {int(g.state_u[s]) * r:g}), "
                f"below the {need[s]:.3f} needed to fly home and keep the reserve")

    # the shortest failing states first, then those whose lower bound falls shortest of the need
    # (the rounding makes the shortest ones spurious more often: a deep deficit survives the exact re-check)
    ids = np.flatnonzero(low)
    deficit = need[ids] - g.state_l[ids] * system.energy.resolution
    deep = ids[np.argsort(-deficit, kind="stable")]
    half = CANDIDATES // 2
    cand = np.concatenate([ids[:half], deep[:half]])
    return _fail(spec, setup, system, g, cand, g.n_states, g.n_transitions, "energy", msg,
                 f"{n:,} reachable state(s) with too little energy to return", {"kind": "energy-unsafe"}, details,
                 need=need, nominal=nominal)


def _plan_goal(system, g) -> np.ndarray:
    out = np.zeros(g.n_states, dtype=bool)
    for v in system.variants:
        sel = np.flatnonzero(g.state_k == v.index)
        gm = np.array([v.manager.variables_of(m)["goal"] == "plan" for m in range(v.manager.n_states)], dtype=bool)
        out[sel] = gm[g.state_m[sel]]
    return out


def _replan_feasible(spec, setup, system, g, nominal) -> Outcome:
    allowed, names = allowed_events(spec, setup, "nominal", nominal)
    goal = _plan_goal(system, g)
    # the replanner's choices (the initial plan is the check's: mission-reachable asks about it)
    starts = np.unique(g.dst[g.replans()])
    bad = []
    for k in np.unique(g.state_k[starts]).tolist():
        within = g.state_k == k
        co = g.coreach(goal & within, allowed, within=within)
        for s in starts[(g.state_k[starts] == k) & ~co[starts]].tolist():
            bad.append(int(s))
    details = {"plans_chosen": len(np.unique(g.state_k[starts])), "choice_points": int(starts.size),
               "infeasible_choices": len(bad)}
    if not bad:
        return Outcome(spec, Result(Verdict.PASS, g.n_states, g.n_transitions, details=details))
    bad.sort()

    def msg(s):
        return f"the plan {system.variants[int(g.state_k[s])].label()} chosen here cannot be flown to its end with nominal events"

    return _fail(spec, setup, system, g, bad, g.n_states, g.n_transitions, "infeasible-plan", msg,
                 f"{len(bad)} replanning choice(s) infeasible", {"kind": "infeasible-plan", "allowed": names}, details,
                 nominal=nominal)


def _goal_mask(spec, system, g, default):
    text = option(spec, "goal", default)
    return text, _predicate(spec, system, g, text, "goal")


def _predicate(spec, system, g, text, key):
    out = np.zeros(g.n_states, dtype=bool)
    for v in system.variants:
        sel = np.flatnonzero(g.state_k == v.index)
        if not sel.size:
            continue
        try:
            jp = JointPredicate(text, system.cl, v.manager)
        except ModelError as exc:
            raise option_error(spec, f"{key}: {exc.reason}") from None
        out[sel] = jp.mask(SimpleNamespace(state_cl=g.state_cl[sel], state_m=g.state_m[sel]))
    return out


def _reachable(spec, setup, system, g, nominal) -> Outcome:
    via = option(spec, "via", "nominal", ("nominal", "any"))
    allowed, names = allowed_events(spec, setup, via, nominal)
    text, gm = _goal_mask(spec, system, g, "goal == plan")
    R = g.bfs(np.array([0]), allowed)
    hits = np.flatnonzero(R.seen & gm)
    n = int(R.seen.sum())
    if hits.size:
        return _witnessed(spec, setup, system, g, R, hits, n, text, names, nominal)
    # the deepest state shown (its trace re-checked exactly); the unreachability itself needs no realisable trace
    # (the abstraction over-approximates the runs), so shallower ones are tried, down to the initial state
    cand = np.flatnonzero(R.seen)
    deep = cand[np.argsort(-R.depth[cand], kind="stable")][:CANDIDATES - 1]
    ids = np.concatenate([deep[deep != 0], [0]])
    return _fail(spec, setup, system, g, ids, n, g.n_transitions, "unreachable",
                 f"the goal '{text}' is not reachable ({via} events); deepest state shown",
                 "the goal is unreachable", {"kind": "unreachable", "goal": text, "allowed": names}, {"goal": text},
                 nominal=nominal)


#: The columns a witness records at every step (the others where they change).
_ALWAYS = ("manager.mode", "manager.plan", "battery", "whereabouts")


def witness_steps(cex: Counterexample) -> dict:
    """A witness trace as the simulator replays it (:meth:`EnergySimulator.replay_steps`): ``{"initial", "steps"}``,
    each step's ``states`` the columns that changed and the mode, plan, battery and whereabouts."""
    tr = cex.trace
    prev = dict(zip(tr.components, tr.initial))
    steps = []
    for st in tr.steps:
        now = dict(zip(tr.components, st.states))
        steps.append({"event": st.event, "issuer": st.issuer,
                      "states": {k: v for k, v in now.items() if k in _ALWAYS or prev.get(k) != v}})
        prev = now
    return {"initial": dict(zip(tr.components, tr.initial)), "steps": steps}


def _witnessed(spec, setup, system, g, R, hits, n, text, names, nominal) -> Outcome:
    """A pass of ``mission-reachable``: a witness, the shortest path to a goal along the allowed events that the
    exact consumptions realise (the abstraction over-approximates: a witness must be re-checked), replayed by the
    reference simulator, which finds the goal true at its end (claim ``reached``).

    None of the first :data:`CANDIDATES` goal states realisable: ``unknown``.  A witness the simulator refutes: an
    internal error.
    """
    ids = hits[np.argsort(R.depth[hits], kind="stable")][:CANDIDATES]
    claim = {"kind": "reached", "goal": text, "allowed": names, "restricted_from": 0}
    details = {"goal": text}
    cex = None
    tried = 0
    for s in ids.tolist():
        tried += 1
        cand, exact, bad = battery_counterexample("reached", setup, system, g, s, f"the goal '{text}' is reached",
                                                  claim, R.path(s))
        if bad is not None:
            return Outcome(spec, Result(Verdict.PASS, n, g.n_transitions, details=details),
                           error=f"internal error: the witness does not replay on the automata ({bad})")
        if exact is not None:
            cex = cand
            break
    details["witnesses_rechecked"] = tried
    if cex is None:
        return Outcome(spec, Result(Verdict.UNKNOWN, n, g.n_transitions, details=details,
                                    reason=f"the goal '{text}' is reached in the abstraction, but none of the {tried} "
                                           "witnesses re-checked is realisable with the exact consumptions "
                                           f"(resolution {system.energy.resolution}): refine the resolution"))
    details.update(witness_length=len(cex.trace.steps), witness=[st.event for st in cex.trace.steps],
                   witness_replans=cex.extra["replans"], witness_energy_exact=cex.extra["energy_exact"],
                   witness_trace={**witness_steps(cex), "claim": claim})
    if not getattr(setup, "replay", True):
        return Outcome(spec, Result(Verdict.PASS, n, g.n_transitions, details=details))
    ok, msg = replay_battery(setup, system, cex, nominal)
    details["witness_replayed"] = ok
    result = Result(Verdict.PASS, n, g.n_transitions, details=details)
    if not ok:
        return Outcome(spec, result, error=f"internal error: the reference simulator refuted the witness ({msg})",
                       replayed=False, replay_message=msg)
    return Outcome(spec, result, replayed=True, replay_message=msg)


def _nonblocking(spec, setup, system, g, nominal) -> Outcome:
    via = option(spec, "via", "nominal", ("nominal", "any"))
    allowed, names = allowed_events(spec, setup, via, nominal)
    text, gm = _goal_mask(spec, system, g, DEFAULT_GOAL)
    co = g.coreach(gm, allowed)
    failing = ~co
    n = int(failing.sum())
    details = {"via": via, "goal": text, "failing_states": n, "failing_exhausted": int((failing & g.exhausted).sum())}
    if not n:
        return Outcome(spec, Result(Verdict.PASS, g.n_states, g.n_transitions, details=details))
    def msg(s):
        return f"no goal is reachable from here with {via} events" + (
            " (battery exhausted)" if g.state_l[s] == EXHAUSTED else "")

    return _fail(spec, setup, system, g, np.flatnonzero(failing), g.n_states, g.n_transitions, "blocking", msg,
                 f"{n:,} reachable joint state(s) cannot reach a goal", {"kind": "blocking", "goal": text,
                                                                          "allowed": names}, details, nominal=nominal)


def _invariant(spec, setup, system, g, nominal) -> Outcome:
    text = spec.options.get("predicate")
    if isinstance(text, list):
        text = text[0]
    pm = _predicate(spec, system, g, text, "predicate")
    bad = ~pm
    n = int(bad.sum())
    details = {"predicate": text, "violating_states": n}
    if not n:
        return Outcome(spec, Result(Verdict.PASS, g.n_states, g.n_transitions, details=details))
    return _fail(spec, setup, system, g, np.flatnonzero(bad), g.n_states, g.n_transitions, "invariant",
                 f"the invariant '{text}' is false here", f"{n:,} reachable state(s) violate the invariant",
                 {"kind": "invariant", "predicate": text}, details, nominal=nominal)


def _completion(spec, setup, system, g, nominal) -> Outcome:
    import scipy.sparse as sparse
    from scipy.sparse.csgraph import connected_components

    env = option_list(spec, "assume", nominal)
    for p in env:
        if not any(fnmatch.fnmatchcase(e.name, p) and e.uncontrollable for e in setup.cl.events):
            raise option_error(spec, f"'assume': '{p}' matches no uncontrollable event")
    start = option(spec, "from", "initial", ("initial", "reachable"))
    envm = setup.event_mask(env)
    allowed = setup.cl.controllable | envm
    names = [e.name for e, ok in zip(setup.cl.events, envm) if ok]
    text, gm = _goal_mask(spec, system, g, DEFAULT_GOAL)
    R = g.bfs(np.array([0]), allowed) if start == "initial" else None
    region = R.seen if R is not None else np.ones(g.n_states, dtype=bool)
    n_states = int(region.sum())
    n_trans = int(np.count_nonzero(allowed[g.ev] & region[g.src]))
    co = g.coreach(gm & region, allowed, within=region)
    blocking = region & ~co
    n_block = int(np.count_nonzero(blocking))
    # cycles with a manager event outside the goal (a charge lowers the counter: only a loop whose charges the
    # rounding absorbs, at the bottom of the battery, or one without charges, closes)
    nodes = region & ~gm
    eids = g.edges_where(allowed, nodes)
    ctrl = setup.cl.controllable
    loops = np.empty(0, dtype=np.int64)
    lab = None
    if eids.size:
        mat = sparse.csr_matrix((np.ones(eids.size, dtype=np.int8), (g.src[eids], g.dst[eids])),
                                shape=(g.n_states, g.n_states))
        _, lab = connected_components(mat, directed=True, connection="strong")
        me = eids[ctrl[g.ev[eids]]]
        loops = me[lab[g.src[me]] == lab[g.dst[me]]]
    details = {"from": start, "assume": list(env), "goal": text, "blocking_states": n_block,
               "blocking_exhausted": int(np.count_nonzero(blocking & g.exhausted)),
               "cycle_manager_edges": int(loops.size)}
    if not n_block and not loops.size:
        return Outcome(spec, Result(Verdict.PASS, n_states, n_trans, details=details))

    def prefix(x):
        if R is not None:
            return R.path(x), 0
        p = path_of(g, x)
        return p, len(p)

    if n_block:
        ids = np.flatnonzero(blocking)
        if R is not None:
            ids = ids[np.argsort(R.depth[ids], kind="stable")]

        def msg(x):
            return "under the environment assumption no goal is reachable from here" + (
                " (battery exhausted)" if g.state_l[x] == EXHAUSTED else "")

        # from the initial state the whole trace keeps to the assumption; from any reachable state only the search
        claim = {"kind": "blocking", "goal": text, "allowed": names, "restricted_from": 0 if R is not None else None}
        out = _fail(spec, setup, system, g, ids, n_states, n_trans, "blocking", msg,
                    f"{n_block:,} state(s) cannot reach a goal under the assumption", claim, details, nominal=nominal,
                    paths=R.path if R is not None else None)
        if out.result is None or out.result.verdict is not Verdict.UNKNOWN or not loops.size:
            return out
        # no blocking trace is realisable: a realisable cycle still decides the check
        cyc = _cycle_outcome(spec, setup, system, g, R, loops, nodes, lab, allowed, names, text, prefix,
                             n_states, n_trans, details, nominal)
        return cyc if cyc.result is not None and cyc.result.verdict is Verdict.FAIL else out
    return _cycle_outcome(spec, setup, system, g, R, loops, nodes, lab, allowed, names, text, prefix,
                          n_states, n_trans, details, nominal)


def _cycle_outcome(spec, setup, system, g, R, loops, nodes, lab, allowed, names, text, prefix, n_states, n_trans,
                   details, nominal) -> Outcome:
    """The failure of a cycle outside the goal with a manager event (``loops``: its manager edges)."""
    # a cycle: the manager edge u -> v whose source is closest to the start
    key = R.depth[g.src[loops]] if R is not None else g.src[loops]
    e_id = int(loops[np.argmin(key)])
    u, v, ev = int(g.src[e_id]), int(g.dst[e_id]), int(g.ev[e_id])
    pre, k = prefix(u)
    if u == v:
        loop = [(ev, u)]
    else:
        inside = nodes & (lab == lab[u])
        back = g.bfs(np.array([v]), allowed, within=inside)
        loop = [(ev, v)] + back.path(u)
    path = pre + loop
    claim = {"kind": "cycle", "goal": text, "allowed": names, "loop_start": len(pre), "restricted_from": k}
    return _fail(spec, setup, system, g, [u], n_states, n_trans, "cycle",
                 f"the manager can loop outside the goal ({len(loop)} steps, from step {len(pre) + 1})",
                 "a cycle outside the goal contains a manager event", claim, details, nominal=nominal,
                 paths=lambda x: path)


def _next_events(system: ReplanSystem, g: ReplanGraph) -> np.ndarray:
    """Per joint state, the closed-loop index of the plan's next controllable event in its plan variant (-1: none)."""
    cl = system.cl
    out = np.full(g.n_states, -1, dtype=np.int64)
    for v in system.variants:
        mgr, plan = v.manager, v.plan
        nxt = np.full(mgr.n_states, -1, dtype=np.int64)
        for m in range(mgr.n_states):
            mode, _stage, pos, _task, goal = mgr.states[m]
            if mgr.modes[mode].follows_plan and not goal and 0 <= pos < plan.end and plan.controllable[pos]:
                nxt[m] = cl.event_index(plan.events[pos])
        sel = g.state_k == v.index
        out[sel] = nxt[g.state_m[sel]]
    return out


def _no_stall(spec, setup, system, g, nominal) -> Outcome:
    cl = system.cl
    via = option(spec, "via", "any", ("nominal", "any"))
    R = None
    names = None
    if via == "any":
        region = np.ones(g.n_states, dtype=bool)
    else:
        allowed, names = allowed_events(spec, setup, via, nominal)
        R = g.bfs(np.array([0]), allowed)
        region = R.seen
    waits, waiting = waiting_automata(spec, setup)
    ne = _next_events(system, g)
    # a dead battery issues nothing: its states are the energy kinds' business, not stalls
    cand = region & (ne >= 0) & ~g.exhausted
    stalled = np.zeros(g.n_states, dtype=bool)
    sp = cl.product
    for e in np.unique(ne[cand]).tolist():
        S = np.flatnonzero(cand & (ne == e))
        c = g.state_cl[S]
        dis = cl.delta_t[e][c] < 0
        S, c = S[dis], c[dis]
        real = np.zeros(S.size, dtype=bool)
        for p, col in zip(sp.participants[e], sp.columns[e]):
            if not waiting[int(p)]:
                real |= col[cl.local[c, int(p)]] < 0
        stalled[S[real]] = True
    n = int(np.count_nonzero(stalled))
    details = {"via": via, "wait_for": list(waits), "stalled_states": n}
    if not n:
        return Outcome(spec, Result(Verdict.PASS, int(region.sum()), g.n_transitions, details=details))
    ids = np.flatnonzero(stalled)
    if R is not None:
        ids = ids[np.argsort(R.depth[ids], kind="stable")]
    s = int(ids[0])
    e = int(ne[s])
    comp, cst = next((a, st) for a, st in cl.disablers(int(g.state_cl[s]), e) if not waiting[cl.names.index(a)])
    claim = {"kind": "stall", "event": cl.event_names[e], "component": comp, "state": cst, "wait_for": list(waits)}
    v = system.variants[int(g.state_k[s])]
    return _fail(spec, setup, system, g, [s], int(region.sum()), g.n_transitions, "stall",
                 f"in mode {v.manager.variables_of(int(g.state_m[s]))['mode']} the plan's next event "
                 f"'{cl.event_names[e]}' is disabled by {comp}={cst}",
                 f"{n:,} state(s) where the plan's next controllable event is disabled", claim, details,
                 nominal=nominal, paths=(lambda x: R.path(x)) if R is not None else None)


_RUNNERS = {"energy-safe": _energy_safe, "replan-feasible": _replan_feasible, "mission-reachable": _reachable,
            "mission-nonblocking": _nonblocking, "mission-invariant": _invariant, "nominal-completion": _completion,
            "no-stall": _no_stall}
