"""Runners of the product kinds of a property file.

Each check kind of :mod:`verifier.formats.properties` maps to a *runner*: a
plain function ``runner(spec, model, ctx) -> Outcome`` that selects the
components, asks an engine through the registry (:func:`verifier.checks.engines.solve`)
and confirms every counterexample with the independent replay of
:mod:`verifier.model.trace`.  A counterexample that does not replay is an
engine bug: the check then reports ``error`` (never ``fail`` on unconfirmed
evidence, never ``pass``).

Bounds are never verdicts: a runner whose engine (or any of its sub-problems,
such as one local synthesis of ``local-modular``) was stopped by a limit
reports ``unknown`` with the figures reached.

The registry :data:`verifier.checks.registry.RUNNERS` maps kinds to runners.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

from ..formats.properties import CheckSpec
from ..model.model import Model
from ..paths import safe_filename
from ..problem import Bounds, Problem
from ..resources import Limits
from ..result import Result, Verdict
from .engines import solve
from .outcome import Context, Outcome

__all__ = ["RUNNERS", "engine_of", "limits_of", "confirm", "confirm_claim", "claimant", "claimant_of", "replay_budget"]


def limits_of(spec: CheckSpec, ctx: Context) -> Limits:
    """The run's limits, tightened by the check's own ``limit_states``."""
    if spec.limit_states is None:
        return ctx.limits
    cur = ctx.limits.max_states
    return replace(ctx.limits, max_states=spec.limit_states if cur is None else min(cur, spec.limit_states))


def engine_of(spec: CheckSpec, ctx: Context) -> str:
    """The engine a check runs on: ``--engine``, else the check's own, else explicit."""
    return ctx.engine or spec.options.get("engine", "explicit")


#: States the reference checker's plain search from a livelock's end state visits (about 10^5 states a
#: second on a few components); a bigger claim is settled by another engine (:func:`_settle_livelock`).
REPLAY_STATES = 200_000
#: The reference checker's budget for the explicit engines' own livelocks (before the BDD settlement).
REPLAY_STATES_OWN = 2_000_000
#: Components up to which those budgets hold; beyond, they shrink in proportion (a state of the
#: search costs about its number of components: 100 automata of a grown transfer line make each
#: state 20 times dearer than 5 do), and never below :data:`REPLAY_STATES_MIN`.
REPLAY_WIDTH = 5
REPLAY_STATES_MIN = 1_000


def replay_budget(states: int, components: int) -> int:
    """The reference checker's state budget for a product of ``components`` automata."""
    if components <= REPLAY_WIDTH:
        return states
    return max(min(states, REPLAY_STATES_MIN), states * REPLAY_WIDTH // components)
#: States the explicit search from a livelock's end state may visit.
SETTLE_STATES = 50_000_000
#: Seconds the BDD settlement may take when the check has no deadline of its own.
SETTLE_SECONDS = 300.0
#: Bound on CUDD's live nodes in the BDD settlement (None: from the memory left, as the BDD engine).
SETTLE_NODES: int | None = None

#: States the explicit meet-in-the-middle search (:mod:`verifier.model.meet`) may hold, for up to
#: :data:`REPLAY_WIDTH` components (scaled down beyond, as :func:`replay_budget`: Python tuples).
MEET_STATES = 2_000_000

#: Engines whose livelock search is the explicit engine's code (their claims are never settled by it).
_EXPLICIT = ("explicit", "partitioned")


def claimant_of(engine: str | None, delegated: str | None = None) -> str:
    """The engine whose search made a claim, from a result's (or a certificate's) ``engine`` and ``delegated``.

    ``engine``, but ``explicit`` for a livelock the SAT engine delegated to the explicit
    engine and for a claim that names no engine."""
    engine = engine or "explicit"
    if engine == "sat" and delegated and "explicit" in delegated:
        return "explicit"
    return engine


def claimant(result: Result) -> str:
    """The engine whose search made ``result``'s claim (:func:`claimant_of` its engine and delegation)."""
    return claimant_of(result.engine, result.delegated)


def _explicit_settle(cex, components, conf, limits: Limits):
    """The explicit engine's breadth-first search from the end state, within :data:`SETTLE_STATES`."""
    from ..explicit.explore import explore
    from ..explicit.product import SyncProduct
    from ..errors import LimitReached
    from ..model.trace import Confirmation

    by_name = {a.name: a for a in components}
    started = [by_name[c].replace(initial=q) for c, q in zip(cex.trace.components, conf.final)]
    product = SyncProduct(started)
    try:
        cap = SETTLE_STATES if limits.max_states is None else min(SETTLE_STATES, limits.max_states)
        space = explore(product, predicate=lambda rows: product.marked(rows), stop_at_violation=True,
                        max_states=cap, limits=limits)
    except LimitReached as exc:
        return Confirmation(False, f"the explicit search from it stopped: {exc.reason}", undecided=True)
    if len(space.bad):
        return Confirmation(False, "a marked state is reachable from the final state (explicit search)")
    if not space.complete:
        return Confirmation(False, f"the explicit search from it stopped: {space.stop_reason}", undecided=True)
    return Confirmation(True, f"confirmed: the trace replays; no marked state among the {space.n_states:,} states "
                              "reachable from its end (explicit search, beyond the replay checker's budget)")


def _bdd_settle(cex, components, conf, limits: Limits):
    """The BDD fixpoints of :func:`verifier.bdd.settle.marked_reachable` from the end state."""
    import time

    from ..model.trace import Confirmation

    try:
        from ..bdd.settle import marked_reachable
    except ImportError as exc:
        return Confirmation(False, f"the BDD settlement is not available ({exc})", undecided=True)
    by_name = {a.name: a for a in components}
    comps = [by_name[c] for c in cex.trace.components]
    timeout = SETTLE_SECONDS
    if limits.deadline is not None:
        timeout = min(timeout, limits.deadline - time.monotonic())
        if timeout <= 0:
            return Confirmation(False, "the BDD search from it did not start: time limit reached", undecided=True)
    bounds = Bounds(max_states=limits.max_states, timeout=timeout, memory_bytes=limits.memory_bytes)
    s = marked_reachable(comps, conf.final, bounds, max_nodes=SETTLE_NODES)
    return _settled(s.reachable, s.reason, "BDD search")


def _settled(reachable: bool | None, reason: str, search: str):
    """The confirmation a settling ``search`` gives: a marked state reachable from the trace's end refutes the
    livelock, none confirms it, no answer leaves it undecided."""
    from ..model.trace import Confirmation

    if reachable is None:
        return Confirmation(False, reason, undecided=True)
    if reachable:
        return Confirmation(False, f"{reason} from the final state ({search})")
    return Confirmation(True, f"confirmed: the trace replays; {reason} from its end ({search}, beyond the "
                              "replay checker's budget)")


def _meet_settle(cex, components, conf, limits: Limits):
    """The explicit forward/backward search of :func:`verifier.model.meet.marked_reachable_local` from the end
    state (subsystems around the unmarked components first, then the whole product)."""
    import time

    from ..model.meet import marked_reachable_local

    by_name = {a.name: a for a in components}
    comps = [by_name[c] for c in cex.trace.components]
    deadline = time.monotonic() + SETTLE_SECONDS
    if limits.deadline is not None:
        deadline = min(deadline, limits.deadline)
    cap = replay_budget(MEET_STATES, len(comps))
    if limits.max_states is not None:
        cap = min(cap, limits.max_states)
    m = marked_reachable_local(comps, conf.final, max_states=cap, deadline=deadline, limits=limits)
    return _settled(m.reachable, m.reason, "explicit meet-in-the-middle search")


def _settle_livelock(cex, components, conf, limits: Limits, claimant: str):
    """Settle a livelock claim the reference checker could not search to the end.

    The trace itself was replayed by :func:`verifier.model.trace.check_counterexample`
    (event by event on the original automata); what is left is "no marked state is
    reachable from the end state".  Two searches on the same original automata started
    in that state can decide it, and a claim is never settled by the engine that made it
    (a bug of that search could both make and confirm it):

    * the BDD fixpoints of :mod:`verifier.bdd.settle` (forward from the state and
      backward from the marked states, in alternation), within the check's deadline
      (at most :data:`SETTLE_SECONDS`), its memory guard and CUDD's node table
      (:data:`SETTLE_NODES`); not for the BDD engine's own claims;
    * the explicit meet-in-the-middle search of :mod:`verifier.model.meet` (forward
      from the state and backward from the marked states, one layer each in turn, on
      the automata alone: no code of the BDD or the explicit engine; first on
      subsystems around the components unmarked at the end, which over-approximate
      the product and so may confirm a claim, never refute it), within
      :data:`MEET_STATES` scaled by the width, the deadline and the memory guard; for
      every claimant;
    * the explicit engine's breadth-first search from the state, within
      :data:`SETTLE_STATES`, the deadline and the memory guard; not for the explicit
      engines' own claims (:func:`claimant`).

    The BDD search comes first: its cost does not grow with the number of states
    reachable from the end (``tline_2_block`` at ``N = 20``: the backward fixpoint holds
    two states and ends in a fraction of a second, where the explicit search cannot
    end).  For the BDD engine's own claims the meet-in-the-middle search takes its
    place: on the blocking lines its backward side is as small as the BDD one.  Each
    decides alone: a refutation by any is an internal error of the claim, a
    confirmation by any confirms.  What none decides is still undecided, and the
    check is ``unknown``.
    """
    from ..model.trace import Confirmation

    tried = []
    settlers = [] if claimant == "bdd" else [_bdd_settle]
    settlers.append(_meet_settle)
    if claimant not in _EXPLICIT:
        settlers.append(_explicit_settle)
    for settle in settlers:
        c = settle(cex, components, conf, limits)
        if not c.undecided:
            return c
        tried.append(c.message)
    return Confirmation(False, "; ".join([conf.message, *tried]), undecided=True)


def confirm_claim(cex, components, who: str, *, predicate=None, limits: Limits | None = None):
    """Replay ``cex`` on ``components`` and settle its claim, as a check run does.

    The reference checker of :mod:`verifier.model.trace` replays the trace and searches
    from a livelock's end within :func:`replay_budget`; a livelock it could not search to
    the end is settled by a search other than the claimant engine ``who``
    (:func:`claimant_of`; :func:`_settle_livelock`).  Used by :func:`confirm` and by the
    certificate audit (:func:`verifier.checks.certify.audit`), so both judge a claim alike.

    Returns
    -------
    verifier.model.trace.Confirmation
        ``undecided`` when no search could decide the claim within ``limits``.
    """
    from ..model.trace import check_counterexample  # a check that passes replays nothing (start-up)

    conf = check_counterexample(cex, components, predicate=predicate,
                                max_states=replay_budget(REPLAY_STATES_OWN if who in _EXPLICIT else REPLAY_STATES,
                                                         len(cex.trace.components)),
                                deadline=None if limits is None else limits.deadline)
    if conf.undecided:
        conf = _settle_livelock(cex, components, conf, limits or Limits(), who)
    return conf


def confirm(spec, result: Result, components, predicate=None, extra=None, limits: Limits | None = None) -> Outcome:
    """The outcome of ``result`` once its counterexample (if any) is replayed on ``components``.

    ``limits`` (the check's) bound the searches that settle a big livelock claim
    (:func:`_settle_livelock`): a check's ``--timeout`` covers its confirmation too."""
    extra = extra or {}
    if result.counterexample is None:
        return Outcome(spec, result, extra=extra)
    conf = confirm_claim(result.counterexample, components, claimant(result), predicate=predicate, limits=limits)
    if conf.undecided:  # evidence that cannot be checked is no verdict
        return Outcome(spec, replace(result, verdict=Verdict.UNKNOWN, counterexample=None,
                                     reason=f"the engine found a {result.counterexample.kind}, but its claim could "
                                            f"not be confirmed ({conf.message})"),
                       replayed=False, replay_message=conf.message, extra=extra)
    if not conf.ok:
        return Outcome(
            spec,
            result,
            error=f"internal error: the counterexample was refuted by the replay checker ({conf.message})",
            replayed=False,
            replay_message=conf.message,
            extra=extra,
        )
    return Outcome(spec, result, replayed=True, replay_message=conf.message, extra=extra)


def _plants_specs(spec: CheckSpec, model: Model):
    return model.plants_and_specs(spec.patterns("plants"), spec.patterns("specs"))


def _certificate_path(spec: CheckSpec, ctx: Context) -> Path | None:
    if ctx.certificate_dir is None:
        return None
    Path(ctx.certificate_dir).mkdir(parents=True, exist_ok=True)
    return Path(ctx.certificate_dir) / f"{safe_filename(spec.name)}.cert.json"


def _solve(spec: CheckSpec, ctx: Context, problem: Problem) -> Result:
    limits = limits_of(spec, ctx)
    bounds = Bounds.from_limits(limits, depth=ctx.depth, stop_early=spec.stop_early or ctx.stop_early,
                                timeout=ctx.timeout)
    return solve(problem, engine_of(spec, ctx), bounds, progress=ctx.progress,
                 certificate_path=_certificate_path(spec, ctx),
                 # with module parameters the file alone compiles to another model: embed the components
                 model_file=None if spec.options.get("params") else spec.model)


def _run_nonblocking(spec, model, ctx):
    comps = model.select(spec.patterns("components"))
    return confirm(spec, _solve(spec, ctx, Problem("nonblocking", comps)), comps, limits=limits_of(spec, ctx))


def _run_controllable(spec, model, ctx):
    plants, specs = _plants_specs(spec, model)
    return confirm(spec, _solve(spec, ctx, Problem("controllable", plants, specs)), plants + specs)


def _run_invariant(spec, model, ctx):
    from ..model.predicate import bind

    comps = model.select(spec.patterns("components"))
    text = spec.options["predicate"]
    pred = bind(text, comps)  # names checked before any engine runs
    return confirm(spec, _solve(spec, ctx, Problem("invariant", comps, predicate=text)), comps, predicate=pred)


def _run_inclusion(spec, model, ctx):
    prop = model.select(spec.patterns("property"))
    names = {a.name for a in prop}
    comps = tuple(a for a in model.select(spec.patterns("components")) if a.name not in names)
    return confirm(spec, _solve(spec, ctx, Problem("inclusion", comps, prop)), comps + tuple(prop))


def _unknown(reason: str, states: int, transitions: int, t0: float, details=None) -> Result:
    return Result(Verdict.UNKNOWN, states, transitions, time.monotonic() - t0, reason=reason, details=details or {})


def _local_failure(loc, limits) -> tuple[Result, tuple]:
    """A counterexample explaining why a local specification is not its own supervisor."""
    from ..explicit.controllability import check_controllability
    from ..explicit.nonblocking import check_nonblocking

    comps = loc.plants + (loc.spec,)
    if not loc.controllable:
        return check_controllability(loc.plants, (loc.spec,), limits=limits), comps
    return check_nonblocking(comps, limits=limits), comps


def _run_local_modular(spec, model, ctx):
    from ..explicit.modular import check_nonconflict, local_modular_synthesis  # (a plain check does not load synthesis)

    t0 = time.monotonic()
    plants, specs = _plants_specs(spec, model)
    limits = limits_of(spec, ctx)
    locs = local_modular_synthesis(plants, specs, limits=limits, progress=ctx.progress)
    extra = {"local": [loc.to_json() for loc in locs]}
    stopped = [loc for loc in locs if not loc.complete]
    if stopped:  # a bound is not a verdict: no local figure is trusted
        n = sum(loc.k[0] for loc in locs)
        return Outcome(spec, _unknown(f"{len(stopped)} local synthesis(es) stopped: {stopped[0].reason}", n, 0, t0),
                       extra=extra)
    bad = [loc for loc in locs if not (loc.controllable and loc.nonblocking)]
    if bad:
        first = bad[0]
        r, comps = _local_failure(first, limits)
        if r.verdict is not Verdict.FAIL:  # the explanation was stopped by a limit, or disagrees
            if r.verdict is Verdict.UNKNOWN:
                return Outcome(spec, _unknown(f"explaining {first.spec.name}: {r.reason}", r.states, r.transitions, t0),
                               extra=extra)
            return Outcome(spec, r, error=f"internal error: the local synthesis of {first.spec.name} found it not "
                                          "controllable and nonblocking, the direct check did not", extra=extra)
        names = ", ".join(b.spec.name for b in bad)
        res = replace(r, seconds=time.monotonic() - t0,
                      reason=f"{len(bad)} specification(s) not controllable and nonblocking w.r.t. their local plants: {names}",
                      details={"failed_specs": [b.spec.name for b in bad]})
        return confirm(spec, res, comps, extra=extra)
    empty = [loc for loc in locs if loc.supervisor is None]
    if empty:  # cannot happen when every local spec is controllable and nonblocking; kept as a guard
        return Outcome(spec, Result(Verdict.FAIL, 0, 0, time.monotonic() - t0, counted=False,
                                    reason="empty local supervisor(s): " + ", ".join(e.spec.name for e in empty)),
                       extra=extra)
    sups = [loc.supervisor for loc in locs]
    r = check_nonconflict(sups, limits=limits, progress=ctx.progress)
    res = replace(r, seconds=time.monotonic() - t0, details={**r.details, "supervisors": len(sups)})
    if r.verdict is Verdict.FAIL:
        res = replace(res, reason="the local supervisors are conflicting")
    return confirm(spec, res, sups, extra=extra)


def _run_supervisor_equivalence(spec, model, ctx):
    from ..explicit.language import check_equivalence
    from ..explicit.modular import local_modular_synthesis
    from ..explicit.synthesis import supcon

    t0 = time.monotonic()
    plants, specs = _plants_specs(spec, model)
    limits = limits_of(spec, ctx)
    mono = supcon(plants, specs, name="supC", limits=limits, progress=ctx.progress)
    if not mono.complete:
        return Outcome(spec, _unknown(f"monolithic supC: {mono.reason}", mono.k_states, mono.k_transitions, t0))
    locs = local_modular_synthesis(plants, specs, limits=limits)
    stopped = [loc for loc in locs if not loc.complete]
    if stopped:
        return Outcome(spec, _unknown(f"{len(stopped)} local synthesis(es) stopped: {stopped[0].reason}",
                                      mono.k_states, mono.k_transitions, t0))
    sups = [loc.supervisor for loc in locs]
    details = {
        "monolithic": {"states": mono.states, "transitions": mono.transitions, "K": [mono.k_states, mono.k_transitions]},
    }
    if mono.supervisor is None or any(s is None for s in sups):
        # an empty supervisor on one side: equal languages iff the other side is empty too
        local_empty = any(s is None for s in sups)
        same = mono.supervisor is None and local_empty
        v = Verdict.PASS if same else Verdict.FAIL
        why = ("both supervisors are empty" if same else
               "the monolithic supervisor is empty, the local ones are not" if mono.supervisor is None else
               "a local supervisor is empty, the monolithic one is not")
        return Outcome(spec, Result(v, 0, 0, time.monotonic() - t0, reason=why, details=details, counted=False))
    comps = (mono.supervisor,) + plants + tuple(sups)
    r = check_equivalence((mono.supervisor,), plants + tuple(sups), limits=limits, progress=ctx.progress)
    res = replace(r, seconds=time.monotonic() - t0, details={**r.details, **details})
    return confirm(spec, res, comps)


RUNNERS = {
    "nonblocking": _run_nonblocking,
    "controllable": _run_controllable,
    "local-modular": _run_local_modular,
    "supervisor-equivalence": _run_supervisor_equivalence,
    "invariant": _run_invariant,
    "inclusion": _run_inclusion,
}
