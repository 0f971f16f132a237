"""The safety kinds with a battery on the SAT engine (``engine = "sat"``; issue 16).

Design note
-----------
Idea
    ``energy-safe`` and ``mission-invariant`` with a ``battery`` are state
    properties of the joint system with battery and replanning, so the SAT
    engine decides them on the encoding of
    :mod:`verifier.mission.energy_encoding` with its usual methods
    (``auto`` = here IC3 first, then BMC to shorten its counterexample: BMC's
    variables numbered first changed IC3's path so that it did not converge;
    ``bmc``, ``kind``, ``ic3``).  IC3 runs without the closed loop's
    sub-product lemmas (measured: with them it did not converge) and with its
    group widening of the manager, whereabouts and battery components.
    Only the closed loop is explored explicitly; the product with the plan
    variants, the whereabouts and the battery is not.

    ===================  =============================================  =====================================
    kind                 property "good"                                verdict
    ===================  =============================================  =====================================
    energy-safe          not exhausted; before a goal, the battery's    PASS = proved (IC3 certificate),
                         low bound at least the safe level of the       FAIL = a realisable BMC trace
                         (variant, whereabouts) (the explicit table)
    mission-invariant    the predicate, in every plan variant           as energy-safe
    mission-reachable    not the goal (``via`` nominal by default:      PASS = a realisable witness, replayed
                         the encoding allows only the controllable      (claim ``reached``); FAIL = "not
                         and nominal events)                            goal" proved by IC3, its certificate
                                                                        validated at run time; else unknown
    ===================  =============================================  =====================================

    ``replan-feasible``, ``mission-nonblocking`` and ``nominal-completion``
    ask for paths from every reachable state (not state properties): with
    ``engine = "sat"`` they run on the explicit engine and say so
    (``delegated``).  ``no-stall`` with a battery is not encoded: an error
    saying "not implemented".

    ``mission-reachable``: the engine's trace to the goal is a candidate
    witness, re-checked for exact energy and replayed by the battery
    simulator exactly as the explicit engine's (``details.witness_trace``);
    a candidate no choice of consumptions realises is blocked and BMC asked
    again (at most ``CANDIDATES`` in all; none realisable: ``unknown``).  An
    unreachable goal is a ``fail`` only with an IC3 invariant of "not goal"
    whose certificate (:mod:`verifier.mission.energy_certificate`) the
    checker validates during the run (written to a temporary folder without
    a certificate directory); a k-induction proof is ``unknown``.

Evidence
    A counterexample is decoded, every step re-executed on the tables
    (:meth:`EnergyEncoding.successor`; a mismatch is an encoding bug), and
    turned into a one-path :class:`~verifier.mission.replan.ReplanGraph`, so
    that exactly the explicit engine's evidence code runs on it
    (:func:`verifier.checks.mission_replan.battery_failure`): the exact energy
    re-check (a trace no choice of consumptions realises is not a failure; a
    prefix may be), the replay on every automaton, and the reference
    simulator with the battery (:mod:`verifier.mission.energy_replay`).  The
    first trace is the shortest (BMC; ``auto`` shortens IC3's).  When it is
    not realisable, BMC is asked again with that final state blocked at that
    depth, then deeper (half of ``CANDIDATES`` traces), then, for
    ``energy-safe``, for traces to the deepest shortfalls (the low bound below
    the safe level minus ``d``, ``d`` from the battery's size down: those
    survive the exact re-check more often, the explicit engine re-checks the
    deepest deficits too); none realisable gives ``unknown`` (refine the
    resolution), as on the explicit engine.

Proofs
    An IC3 invariant is shrunk and, with a certificate directory, written as
    a certificate (:mod:`verifier.mission.energy_certificate`; its checker
    rebuilds the system from the hashed files but shares the encoding module).
    On fig6_3's 6-unit pass IC3 converges in about 10 s since its group
    widening (``docs/benchmarks.md``); a pass IC3 does not prove within the
    budget is ``unknown``, never ``fail``.

Limitations
    ``states`` and ``transitions`` are 0 (not counted).  The blocked-state
    search for a realisable trace may take many BMC calls when the rounding
    makes most abstract failures spurious.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..errors import LimitReached, ModelError
from ..mission.energy import EXHAUSTED
from ..mission.energy_encoding import (
    EnergyEncoding,
    battery_predicate_formula,
    energy_safe_formula,
    make_energy_problem,
    need_levels,
)
from ..mission.replan import ReplanGraph
from ..sat.formula import f_not
from ..mission.setup import allowed_events, nominal_events, option, option_error
from ..result import Result, Verdict
from .mission_replan import (CANDIDATES, SAT_BATTERY_KINDS, battery_counterexample, battery_failure,
                             replan_setup, replay_battery, witness_steps)
from .mission_sat import certified_proof, sat_options
from .outcome import Outcome

__all__ = ["SAT_BATTERY_KINDS", "run_graph", "run_replan_sat"]



def run_graph(enc: EnergyEncoding, run) -> ReplanGraph:
    """A one-path :class:`ReplanGraph` of a decoded SAT run (state ``i`` after step ``i``), re-executed on the tables.

    Raises
    ------
    AssertionError
        A step of the run is not a joint transition, or the solver's states differ from the tables' (encoding bug).
    """
    system, cl = enc.system, enc.system.cl
    state = enc.initial_state()
    if tuple(run.states[0]) != state:
        raise AssertionError("SAT run: the first state is not the initial state")  # pragma: no cover
    c = 0
    rows = [(0, enc.decode_state(state))]
    evs = []
    for j, st in zip(run.events, run.states[1:]):
        nxt = enc.successor(state, j)
        if nxt is None or tuple(nxt) != tuple(st):
            raise AssertionError(f"SAT run: step '{enc.events[j].name}' differs from the tables")  # pragma: no cover
        b = enc.closed_loop_event(j)
        c = int(cl.delta_t[b, c])
        if c < 0 or tuple(cl.local[c].tolist()) != tuple(st[:enc.n_cl]):
            raise AssertionError("SAT run: the closed-loop state differs from the compiled tables")  # pragma: no cover
        state = tuple(st)
        rows.append((c, enc.decode_state(state)))
        evs.append(b)
    g = ReplanGraph(system)
    n = len(rows)
    g.state_cl = np.array([r[0] for r in rows], dtype=np.int32)
    for col, key in (("state_k", "k"), ("state_m", "m"), ("state_w", "w"), ("state_l", "a"), ("state_u", "b")):
        setattr(g, col, np.array([r[1][key] for r in rows], dtype=np.int32))
    g.parent = np.arange(-1, n - 1, dtype=np.int64)
    g.pevent = np.array([-1] + evs, dtype=np.int64)
    g.src = np.arange(n - 1, dtype=np.int64)
    g.dst = np.arange(1, n, dtype=np.int64)
    g.ev = np.array(evs, dtype=np.int16)
    g.layer_starts = list(range(n + 1))
    return g


def run_replan_sat(spec, model, ctx, t0: float) -> Outcome:
    """Run ``energy-safe`` or ``mission-invariant`` with a battery on the SAT engine (see the module docstring)."""
    from ..sat.engine import ENGINES, Method

    method = Method(option(spec, "method", "auto", [m.value for m in Method]))
    # no sub-product lemmas of the closed loop: with them IC3 did not converge on fig6_3 with 6 units in 60 s,
    # without them (and with the group widening of verifier.sat.ic3.IC3.widen) it proves it in 8 s (docs/benchmarks.md)
    opts = replace(sat_options(spec, ctx), lemmas=False)
    try:
        setup, build, _key = replan_setup(spec, model, ctx, ctx.progress)
        nominal = nominal_events(spec, setup)
        names = None
        if spec.kind == "mission-reachable":  # as on the explicit engine: nominal events by default
            via = option(spec, "via", "nominal", ("nominal", "any"))
            allowed, names = allowed_events(spec, setup, via, nominal)
        else:
            via, allowed = "any", None  # as on the explicit engine: every event, faults included
        t_enc = time.monotonic()
        system = build()
        enc = EnergyEncoding(system, allowed)
    except LimitReached as exc:
        return Outcome(spec, Result(Verdict.UNKNOWN, 0, 0, time.monotonic() - t0, reason=str(exc)))
    details: dict = {"via": via, "energy": system.describe()}
    text = None
    if spec.kind == "energy-safe":
        good = energy_safe_formula(enc)
    elif spec.kind == "mission-reachable":
        text = option(spec, "goal", "goal == plan")
        try:
            good = f_not(battery_predicate_formula(enc, text))
        except ModelError as exc:
            raise option_error(spec, f"goal: {exc.reason}") from None
        details["goal"] = text
    else:
        text = spec.options.get("predicate")
        if isinstance(text, list):
            text = text[0]
        try:
            good = battery_predicate_formula(enc, text)
        except ModelError as exc:
            raise option_error(spec, f"predicate: {exc.reason}") from None
        details["predicate"] = text
    problem = make_energy_problem(enc, good)
    details["encoding_seconds"] = round(time.monotonic() - t_enc, 3)
    deadline = None if opts.timeout is None else t0 + opts.timeout
    er = _ic3_first(problem, opts, deadline, ctx.progress) if method is Method.AUTO else \
        ENGINES[method](problem, opts, deadline, progress=ctx.progress)
    # the sizes after the run: they number the step's variables first, which changed IC3's path (measured slower)
    details.update({"step_clauses": enc.step_size(), **enc.manager_sizes(), **enc.energy_sizes(), "counter": "one-hot"})
    details.update({"clauses": er.clauses, "solver": opts.solver})
    details.update({k: v for k, v in er.stats.items() if k not in details})

    def finish(out, proof=None):
        r = out.result
        if r is not None:
            out = replace(out, result=replace(r, seconds=time.monotonic() - t0, engine="sat", method=er.method,
                                              depth=er.depth, counted=False, proof=proof,
                                              details={**details, **r.details}))
        return out

    if spec.kind == "mission-reachable":
        return finish(*_reachable(spec, ctx, setup, system, enc, problem, er, text, names, nominal, opts, deadline,
                                  details, t0, via))
    if er.verdict is Verdict.FAIL:
        return finish(_failure(spec, setup, system, enc, problem, er.run, text, nominal, opts, deadline,
                               bool(er.stats.get("shortest", True))))
    if er.verdict is Verdict.PASS:
        from ..mission.energy_certificate import energy_certificate

        proof = certified_proof(spec, ctx, problem, er, opts, deadline, details, lambda pr, engine: energy_certificate(
            spec, setup, system, enc, pr, via=via, nominal=nominal, predicate=text, engine=engine), what="battery")
        return finish(Outcome(spec, Result(Verdict.PASS, 0, 0, time.monotonic() - t0, details=details)), proof)
    return finish(Outcome(spec, Result(Verdict.UNKNOWN, 0, 0, time.monotonic() - t0, reason=er.reason,
                                       details=details)))


def _reachable(spec, ctx, setup, system, enc, problem, er, text, names, nominal, opts, deadline, details, t0, via):
    """``mission-reachable`` with a battery on SAT: ``(outcome, proof)``.

    The engine ran on "not goal".  Its trace (the shortest: BMC, or IC3's shortened) is a candidate witness: re-checked
    for exact energy, then replayed by the battery simulator (claim ``reached``), as the explicit engine's witness
    (:func:`verifier.checks.mission_replan.witness_steps`, ``details.witness_trace``).  A candidate that no choice
    of consumptions realises is blocked and BMC asked again (up to ``CANDIDATES`` traces); none realisable:
    ``unknown``.  "Not goal" proved (an IC3 invariant, its certificate validated by the independent checker): the
    goal is unreachable, ``fail``; any other proof, or a certificate that does not validate: not a verdict.
    """
    claim = {"kind": "reached", "goal": text, "allowed": names, "restricted_from": 0}

    def judge(g):
        s = g.n_states - 1
        cex, exact, bad = battery_counterexample("reached", setup, system, g, s, f"the goal '{text}' is reached",
                                                 claim)
        if bad is not None:
            return Outcome(spec, Result(Verdict.PASS, 0, 0, details={}),
                           error=f"internal error: the witness does not replay on the automata ({bad})")
        if exact is None:
            return None
        d = dict(witness_length=len(cex.trace.steps), witness=[st.event for st in cex.trace.steps],
                 witness_replans=cex.extra["replans"], witness_energy_exact=cex.extra["energy_exact"],
                 witness_trace={**witness_steps(cex), "claim": claim})
        if not getattr(setup, "replay", True):
            return Outcome(spec, Result(Verdict.PASS, 0, 0, details=d))
        ok, msg = replay_battery(setup, system, cex, nominal)
        d["witness_replayed"] = ok
        res = Result(Verdict.PASS, 0, 0, details=d)
        if not ok:
            return Outcome(spec, res, error=f"internal error: the reference simulator refuted the witness ({msg})",
                           replayed=False, replay_message=msg)
        return Outcome(spec, res, replayed=True, replay_message=msg)

    if er.verdict is Verdict.FAIL:
        out = judge(run_graph(enc, er.run))
        tried = 1
        if out is None:
            out, n = _search_with(enc, problem, len(er.run.events), opts.depth, [er.run.states[-1]], CANDIDATES - 1,
                                  opts, deadline, judge)
            tried += n
        if out is None:
            return Outcome(spec, Result(Verdict.UNKNOWN, 0, 0, details={"witnesses_rechecked": tried},
                                        reason=f"the goal '{text}' is reached in the abstraction, but none of the "
                                               f"{tried} witnesses re-checked is realisable with the exact "
                                               f"consumptions (resolution {system.energy.resolution}): refine the "
                                               "resolution")), None
        r = out.result
        return replace(out, result=replace(r, details={**r.details, "witnesses_rechecked": tried,
                                                       "shortest": bool(er.stats.get("shortest", True)) and tried == 1})), None
    if er.verdict is Verdict.PASS:
        if er.proof is None or er.proof.kind != "invariant":
            return Outcome(spec, Result(Verdict.UNKNOWN, 0, 0, details={},
                                        reason=f"'not goal' proved by {er.method} without an inductive invariant: "
                                               "an unreachable goal needs a certified IC3 proof (method ic3 or "
                                               "auto)")), None
        import tempfile
        from pathlib import Path

        from ..mission.energy_certificate import energy_certificate
        from .proofs import validate_certificate

        with tempfile.TemporaryDirectory() as tmp:
            c = ctx if ctx.certificate_dir is not None else replace(ctx, certificate_dir=tmp)
            proof = certified_proof(spec, c, problem, er, opts, deadline, details,
                                    lambda pr, engine: energy_certificate(spec, setup, system, enc, pr, via=via,
                                                                          nominal=nominal, predicate=text,
                                                                          engine=engine), what="battery")
            try:
                v = validate_certificate(proof.certificate, solver=None,
                                         timeout=None if deadline is None else max(deadline - time.monotonic(), 1.0))
            except LimitReached as exc:
                return Outcome(spec, Result(Verdict.UNKNOWN, 0, 0, details={},
                                            reason=f"the goal is unreachable (IC3), but the certificate's check "
                                                   f"stopped: {exc}")), None
            details["certificate_validated"] = v.valid
            if ctx.certificate_dir is None:
                proof = replace(proof, certificate=None)
            else:
                proof = replace(proof, certificate=str(Path(proof.certificate)))
        if not v.valid:
            return Outcome(spec, Result(Verdict.UNKNOWN, 0, 0, details={}),
                           error=f"internal error: the certificate of the unreachable goal does not validate "
                                 f"({v.message})"), None
        return Outcome(spec, Result(Verdict.FAIL, 0, 0, reason="the goal is unreachable (proved)",
                                    details={})), proof
    return Outcome(spec, Result(Verdict.UNKNOWN, 0, 0, reason=er.reason, details={})), None


def _ic3_first(problem, opts, deadline, progress):
    """``auto`` with a battery: IC3 first (on the fresh encoding), then BMC to shorten a counterexample.

    The engine's ``auto`` runs BMC to a small depth first; its variables, numbered before IC3's, changed IC3's
    path so that the 6-unit pass of fig6_3 did not converge in 150 s (with IC3 first: 10 s user CPU).
    """
    from dataclasses import replace as dc_replace

    from ..sat.engine import ENGINES, Method
    from ..sat.bmc import check_bmc

    r = ENGINES[Method.IC3](problem, opts, deadline, progress=progress)
    if r.verdict is not Verdict.FAIL or len(r.run) <= 1:
        return dc_replace(r, method="auto:ic3", stats=dict(r.stats, shortest=True))
    s = check_bmc(problem, depth=len(r.run) - 1, deadline=deadline, solver=opts.solver, progress=progress)
    if s.verdict is Verdict.FAIL:
        return dc_replace(s, method="auto:ic3+bmc", clauses=r.clauses + s.clauses,
                          stats=dict(r.stats, shortest=True, ic3_length=len(r.run)))
    return dc_replace(r, method="auto:ic3+bmc", stats=dict(r.stats, shortest=s.depth >= len(r.run) - 1))


def _outcome_of(spec, setup, system, g, text, nominal, details) -> Outcome:
    """The explicit engine's evidence of the last state of the one-path graph ``g``."""
    s = g.n_states - 1
    r = system.energy.resolution
    if spec.kind == "energy-safe":
        need = np.zeros(g.n_states)
        for i in range(g.n_states):
            need[i] = need_levels(system, system.variants[int(g.state_k[i])])[0][int(g.state_w[i])]

        def msg(x):
            if g.state_l[x] == EXHAUSTED:
                return "the battery may be exhausted here"
            return (f"the battery may be as low as {int(g.state_l[x]) * r:g} (at most {int(g.state_u[x]) * r:g}), "
                    f"below the {need[x]:.3f} needed to fly home and keep the reserve")

        return battery_failure(spec, setup, system, g, [s], 0, 0, "energy", msg,
                               "a reachable state with too little energy to return", {"kind": "energy-unsafe"},
                               dict(details), need=need, nominal=nominal)
    return battery_failure(spec, setup, system, g, [s], 0, 0, "invariant", f"the invariant '{text}' is false here",
                           "a reachable state violates the invariant", {"kind": "invariant", "predicate": text},
                           dict(details), nominal=nominal)


def _failure(spec, setup, system, enc, problem, run, text, nominal, opts, deadline, shortest=True) -> Outcome:
    """The first realisable counterexample, from BMC's shortest on (see the module docstring)."""
    g = run_graph(enc, run)
    out = _outcome_of(spec, setup, system, g, text, nominal, {"shortest": shortest})
    if out.result is None or out.result.verdict is not Verdict.UNKNOWN:
        return out
    tried = 1
    k0 = len(run.events)
    searches = [(problem, k0, [run.states[-1]], CANDIDATES // 2, opts.depth)]
    if spec.kind == "energy-safe":  # then the deepest shortfalls first (as the explicit engine re-checks them)
        for d in range(enc.H + 1, 0, -1):
            searches.append((make_energy_problem(enc, energy_safe_formula(enc, d)), k0, [], 4,
                             min(opts.depth, 2 * k0 + 20)))
    for prob, k, blocked, budget, kmax in searches:
        if tried >= CANDIDATES:
            break
        got = _search(spec, setup, system, enc, prob, k, kmax, blocked, min(budget, CANDIDATES - tried), text,
                      nominal, opts, deadline)
        tried += got[1]
        if got[0] is not None:
            nxt = got[0]
            return replace(nxt, result=replace(nxt.result, details={**nxt.result.details,
                                                                    "sat_traces_rechecked": tried}))
    r = out.result
    return replace(out, result=replace(r, details={**r.details, "sat_traces_rechecked": tried},
                                       reason=r.reason.replace("none of the 1 traces", f"none of the {tried} traces")))


def _search(spec, setup, system, enc, problem, k, kmax, blocked, budget, text, nominal, opts, deadline):
    """BMC from depth ``k`` for a realisable trace to a bad state of ``problem``; ``(outcome or None, traces tried)``."""
    def judge(g):
        nxt = _outcome_of(spec, setup, system, g, text, nominal, {"shortest": False})
        return nxt if nxt.result is not None and nxt.result.verdict is not Verdict.UNKNOWN else None

    return _search_with(enc, problem, k, kmax, blocked, budget, opts, deadline, judge)


def _search_with(enc, problem, k, kmax, blocked, budget, opts, deadline, judge):
    """BMC from depth ``k`` for a trace to a bad state of ``problem`` that ``judge`` (its one-path graph -> outcome
    or None) accepts; ``(outcome or None, traces tried)``.

    A rejected trace's final state is blocked at its depth (guarded: it stays possible deeper).
    """
    from ..sat.bmc import Unrolling
    from ..sat.solver import solve_until

    tried = 0
    with Unrolling(problem, solver=opts.solver) as u:
        while tried < budget and k <= kmax:
            u.extend(k)
            p, defs = enc.formula(problem.good, k)
            u.solver.append_formula(defs)
            act = enc.pool.id(("bmc-bad", id(problem), k))
            u.solver.add_clause([-act, -p])
            blk = enc.pool.id(("bmc-blocked", id(problem), k))
            for st in blocked:
                u.solver.add_clause([-blk] + [-x for x in enc.state_units(st, k)])
            blocked = []
            got = solve_until(u.solver, [act, blk], deadline)
            if got is None:
                break
            if not got:
                k += 1
                continue
            tried += 1
            found = enc.run_from(enc.model_array(u.solver.get_model()), k)
            nxt = judge(run_graph(enc, found))
            if nxt is not None:
                return nxt, tried
            blocked.append(found.states[-1])
    return None, tried
