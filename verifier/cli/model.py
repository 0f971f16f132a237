"""CLI commands on models: ``check``, ``stats``, ``nonblocking``, ``controllable`` (``synth``: :mod:`.synth`)."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click

from ..checks.engines import ENGINES
from ..checks.outcome import Context, Outcome, exit_code
from ..checks.registry import check_state_name_components, run_check
from ..formats.io import load_model
from . import command
from .options import (cluster_note, emit_json, execution_of, execution_options, json_options, markdown_mode,
                      markdown_options, param_options, refuse, spec_inputs)
from ..formats.properties import CheckSpec, load_properties
from ..report.render import ProgressPrinter, counterexample_table, table
from ..resources import Limits, peak_rss_bytes
from ..formats.text import json_dumps, resolved

STATES_CHOICE = click.Choice(["changed", "all", "none"])


def _limits(limit_states, timeout) -> Limits:
    return Limits.with_timeout(timeout, max_states=limit_states)


def _progress(quiet: bool, json_out: bool) -> ProgressPrinter:
    """The status line on stderr: only on a terminal, never with --quiet or --json."""
    return ProgressPrinter.for_terminal(sys.stderr, quiet=quiet or json_out)


def _sat(r) -> bool:
    """Whether ``r`` was decided without enumerating the state space (no figures to show)."""
    return r is not None and not r.counted and r.engine != "explicit"


def _engine_cell(r) -> str:
    if r.engine == "explicit" or r.counted:
        return r.engine + (" (delegated)" if r.delegated else "")
    return f"{r.engine} {r.method}, depth {r.depth if r.depth is not None else '?'}"


def _rows(outcomes, with_engine: bool = False):
    rows = []
    for o in outcomes:
        r = o.result
        sat = _sat(r)  # the SAT engine enumerates no states: no figures to show
        row = [
            o.spec.name,
            o.spec.kind,
            o.verdict.upper(),
            f"{r.states:,}" if r and not sat else "-",
            f"{r.transitions:,}" if r and not sat else "-",
            f"{r.seconds:.2f}" if r else "-",
        ]
        if with_engine:
            row.append(_engine_cell(r) if r else "-")
        rows.append(row)
    return rows


def policy_place(cex, props):
    """:func:`verifier.mission.locate.policy_place` for a mission counterexample's JSON, else ``None``
    (a model check's output imports nothing of the mission layer)."""
    setup = cex.get("setup") if isinstance(cex, dict) else None
    if not (isinstance(setup, dict) and setup.get("policy")):
        return None
    from ..mission.locate import policy_place as locate

    return locate(cex, props)


def _place_cell(cex, props) -> str:
    """``line (mode M, stage S)`` of a failure group's trace in the policy file, or ``-``."""
    place = policy_place(cex, props)
    if place is None:
        return "-"
    return (f"{place.line}: " if place.line else "") + place.where


def _print_outcomes(outcomes, *, states: str, header: str | None = None) -> None:
    if header:
        click.echo(header)
    # an engine column only when some check ran on the SAT engine (the usual table stays as it was)
    with_engine = any(o.result is not None and (o.result.engine != "explicit" or o.result.delegated) for o in outcomes)
    cols = ["check", "kind", "verdict", "states", "transitions", "seconds"] + (["engine"] if with_engine else [])
    click.echo(table(cols, _rows(outcomes, with_engine), right=[3, 4, 5]))
    for o in outcomes:
        r = o.result
        if o.error:
            click.echo(f"\n{o.spec.name}: ERROR: {o.error}")
            continue
        if r is None:
            continue
        if o.mismatch:
            click.echo(f"\n{o.spec.name}: MISMATCH (the check holds; a figure differs from its expect): {o.mismatch}")
        elif r.verdict.value == "unknown":
            click.echo(f"\n{o.spec.name}: UNKNOWN: {r.reason}")
        elif r.verdict.value == "fail":
            click.echo(f"\n{o.spec.name}: FAIL" + (f": {r.reason}" if r.reason else ""))
            if r.counterexample is not None:
                click.echo(counterexample_table(r.counterexample, states=states, names=getattr(o.spec, "state_names", None)))
                place = policy_place(r.counterexample.to_json(states="none"), o.spec.file)
                if place is not None:  # a mission counterexample: the manager's choice fails, at this place
                    click.echo(place.text())
                settled = o.replayed and o.replay_message not in (None, "confirmed")  # by a search beyond its budget
                click.echo("replayed by the reference checker: " + ("yes" if o.replayed else "NO")
                           + (f" ({o.replay_message.removeprefix('confirmed: ')})" if settled else ""))
            groups = r.details.get("failure_groups") if r.details else None
            if groups:
                traced = [g for g in groups if g.get("counterexample")]
                rest = len(groups) - len(traced)
                groups = traced
                click.echo(
                    f"\nfailure groups (fault sequence -> failing states, shortest first): {len(traced)} with a trace"
                    + (f", {rest} more in the JSON" if rest else "")
                )
                click.echo(
                    table(
                        ["faults", "states", "length", "replayed", "policy", "first trace"],
                        [
                            [" ".join(g.get("faults", [])) or "(none)", f"{g.get('states', 0):,}", g.get("length"),
                             "yes" if g.get("replayed") else "NO", _place_cell(g.get("counterexample"), o.spec.file),
                             " ".join((g.get("counterexample") or {}).get("events", []))[:90]]
                            for g in groups
                        ],
                        right=[1, 2],
                    )
                )
    counts = {}
    for o in outcomes:
        counts[o.verdict] = counts.get(o.verdict, 0) + 1
    click.echo("\n" + ", ".join(f"{n} {v}" for v, n in sorted(counts.items())))


def _common_limits(f):
    f = click.option("--limit-states", type=click.IntRange(min=1), default=None, help="Stop with 'unknown' (exit 3) beyond this many states.")(f)
    f = click.option("--timeout", type=click.FloatRange(min=0, min_open=True), default=None, help="Seconds per check before 'unknown' (exit 3).")(f)
    f = click.option("--quiet", "-q", is_flag=True, help="No progress on stderr (none with --json either; with --json-out FILE: no table on stdout).")(f)
    f = click.option("--states", "states_mode", type=STATES_CHOICE, default="changed", show_default=True, help="Component states shown per counterexample step.")(f)
    return f


def _engine_opts(f):
    f = click.option("--engine", type=click.Choice(list(ENGINES)), default=None, help="Engine (default: each check's own, else explicit). bdd: symbolic fixpoints (CUDD). auto: explicit, compositional, BDD, SAT in an order chosen by the model, the next when one stops at a limit. compositional: abstraction step by step (nonblocking, controllable, inclusion). portfolio: the engines racing, the first conclusive answer wins.")(f)
    f = click.option("--depth", type=click.IntRange(min=0), default=50, show_default=True, help="SAT engine: BMC bound / largest k / IC3 frames.")(f)
    f = click.option("--certificate-dir", type=click.Path(file_okay=False, path_type=Path), default=None, help="Write proof certificates here (SAT engine proofs; mission-generic passes; passes with a battery of energy-safe, replan-feasible, mission-invariant, mission-nonblocking, nominal-completion and no-stall).")(f)
    return f


def _context(limit_states, timeout, prog, stop_early=False, engine=None, depth=50, certificate_dir=None) -> Context:
    return Context(
        limits=_limits(limit_states, timeout),
        progress=prog,
        stop_early=stop_early,
        engine=engine,
        depth=depth,
        timeout=timeout,
        certificate_dir=certificate_dir,
    )


JSON_OPT = json_options


@command("check")
@click.argument("properties", type=click.Path(dir_okay=False, path_type=Path))
@JSON_OPT
@click.option("--only", multiple=True, help="Run only the checks with these names.")
@click.option("--stop-early", is_flag=True, help="Stop each search at its first counterexample (state counts partial).")
@click.option("--all-failures", is_flag=True, help="Mission checks: every failing state grouped by its fault sequence, one trace per group.")
@click.option("--max-groups", type=click.IntRange(min=1), default=None, help="With --all-failures: at most this many groups per check.")
@click.option("--junit", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Also write a JUnit XML report (one testcase per check).")
@click.option("--sarif", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Also write a SARIF 2.1.0 log.")
@markdown_options
@click.option("--html", "html_dir", type=click.Path(file_okay=False, path_type=Path), default=None, help="Also write a self-contained HTML report, DIR/index.html.")
@_common_limits
@_engine_opts
@execution_options
@click.option("--partitioned", is_flag=True, help="Each state space hash-partitioned over the cluster's workers (needs --workers or --scheduler; nonblocking and invariant checks, the others say 'not implemented').")
def check_cmd(properties, json_out, only, stop_early, all_failures, max_groups, junit, sarif, markdown, markdown_append, html_dir, limit_states, timeout, quiet, states_mode, engine, depth, certificate_dir, workers, scheduler, partitioned):
    """Run the checks of a property file (TOML) and report one row per check.

    Exit 0 if every check holds, 1 if one fails, 2 on bad input or internal
    error, 3 if a limit left a check undecided, 4 if the checks hold but a
    figure differs from an ``expect`` (mismatch).  Every report is written
    atomically; none may be one of the run's input files.
    """
    markdown, md_append = markdown_mode(markdown, markdown_append)
    pf = load_properties(properties)
    check_state_name_components(pf)
    checks = [c for c in pf.checks if not only or c.name in only]
    missing = set(only) - {c.name for c in pf.checks}
    if missing:
        raise click.UsageError(f"no check named {', '.join(sorted(missing))} in {properties}")
    refuse({"--json-out": json_out, "--junit": junit, "--sarif": sarif,
            ("--markdown-append" if markdown_append else "--markdown"): markdown,
            "--html": None if html_dir is None else Path(html_dir) / "index.html"},
           [("property file", properties)] + spec_inputs(checks))
    execution = execution_of(workers, scheduler, pf)
    prog = _progress(quiet, json_out is not None)
    outcomes = []
    t0 = time.monotonic()
    peak = None
    if partitioned:  # each state space hash-partitioned over the cluster's workers (verifier.cluster.partitioned)
        outcomes, peak = _check_partitioned(execution, checks, prog, quiet, limit_states, timeout, stop_early,
                                            engine, depth, certificate_dir)
    elif execution.distributed:  # the same checks as jobs of a Dask cluster (verifier.cluster)
        outcomes, peak = _check_on_cluster(execution, checks, all_failures, max_groups, prog, quiet,
                                           limit_states, timeout, stop_early, engine, depth, certificate_dir)
    else:
        for i, spec in enumerate(checks, 1):
            prog.begin(i, len(checks), spec.name)
            if all_failures:
                from ..checks.mission import with_all_failures

                spec = with_all_failures(spec, max_groups)
            ctx = _context(limit_states, timeout, prog, stop_early, engine, depth, certificate_dir)
            try:
                out = run_check(spec, ctx)
            finally:
                prog.clear()
            outcomes.append(out)
    code = exit_code(outcomes)
    doc = {
        "properties": str(properties),
        "checks": [o.to_json(states=states_mode) for o in outcomes],
        "seconds": round(time.monotonic() - t0, 3),
        "peak_memory_bytes": peak_rss_bytes() if peak is None else peak,
        "exit_code": code,
    }
    if json_out not in (None, "-"):  # the run's directory seen from the JSON file: rebuilt reports find the inputs
        from ..report.saved import ROOT_KEY, root_of

        doc[ROOT_KEY] = root_of(json_out)
    if junit or sarif or markdown or html_dir:
        from ..report import write_all  # reports of the JSON doc (issue 7)

        write_all(doc, junit=junit, sarif=sarif, markdown=markdown, html=html_dir, outcomes=outcomes, markdown_append=md_append)
    if json_out is not None:
        emit_json(doc, json_out)
        if json_out != "-" and not quiet:
            _print_outcomes(outcomes, states=states_mode)
    else:
        models = sorted({str(c.model) for c in checks})
        _print_outcomes(outcomes, states=states_mode, header="model: " + ", ".join(models) + "\n")
    sys.exit(code)


def _check_on_cluster(execution, checks, all_failures, max_groups, prog, quiet, limit_states, timeout, stop_early,
                      engine, depth, certificate_dir):
    """The outcomes of ``checks`` run as jobs of the cluster of ``execution``, and the peak memory of the run."""
    from ..cluster.jobs import ContextRecipe, checks_on_cluster

    if all_failures:
        from ..checks.mission import with_all_failures

        checks = [with_all_failures(spec, max_groups) for spec in checks]
    recipe = ContextRecipe(timeout, limit_states, stop_early, engine, depth, timeout,
                           None if certificate_dir is None else str(certificate_dir))
    cluster_note(execution, f"{len(checks)} check(s)", quiet)
    done = [0]

    def finished(i, out):
        done[0] += 1
        prog.begin(done[0], len(checks), f"{out.spec.name} finished")

    try:
        return checks_on_cluster(execution, checks, recipe, finished)
    finally:
        prog.clear()


def _check_partitioned(execution, checks, prog, quiet, limit_states, timeout, stop_early, engine, depth,
                       certificate_dir):
    """The outcomes of ``checks`` with the partitioned search on the cluster of ``execution``, and the peak memory."""
    from ..cluster import ClusterError
    from ..cluster.partitioned import partitioned_checks

    if not execution.distributed:
        raise ClusterError("--partitioned spreads each state space over the workers of a cluster: give --workers N "
                           "or --scheduler ADDRESS")
    if engine not in (None, "explicit", "partitioned"):
        raise ClusterError(f"--partitioned is the explicit search spread over the workers; it cannot run with "
                           f"--engine {engine}")
    cluster_note(execution, f"{len(checks)} check(s), each state space partitioned over the workers", quiet)

    def each(i, spec):
        prog.begin(i + 1, len(checks), spec.name)

    try:
        return partitioned_checks(execution, checks, lambda: _context(limit_states, timeout, prog, stop_early, None,
                                                                      depth, certificate_dir), each)
    finally:
        prog.clear()


def _single(kind: str, model_path: Path, options: dict, json_out, limit_states, timeout, quiet, states_mode, stop_early=False, engine=None, depth=50, certificate_dir=None):
    given = options.get("params")
    label = model_path.stem + (f"[{','.join(f'{k}={v}' for k, v in given.items())}]" if given else "")
    spec = CheckSpec(f"{label}:{kind}", kind, resolved(model_path), options, stop_early=stop_early)
    refuse({"--json-out": json_out}, [("model", model_path)])
    prog = _progress(quiet, json_out is not None)
    prog.begin(1, 1, spec.name)
    out: Outcome = run_check(spec, _context(limit_states, timeout, prog, stop_early, engine, depth, certificate_dir))
    prog.clear()
    if json_out is not None:
        emit_json(out.to_json(states=states_mode), json_out)
    else:
        _print_outcomes([out], states=states_mode)
    sys.exit(out.exit_code)


@command("nonblocking")
@click.argument("model", type=click.Path(path_type=Path))
@click.option("--components", "-c", multiple=True, help="Component names or globs (default: all but property automata).")
@param_options
@JSON_OPT
@_common_limits
@click.option("--stop-early", is_flag=True,
              help="Stop the search at the first BFS layer with a deadlock, as the Waters conflict checker does: a "
                   "shortest deadlock (not always a shortest blocking trace) and partial state counts.")
@_engine_opts
def nonblocking_cmd(model, components, params, json_out, limit_states, timeout, quiet, states_mode, stop_early, engine,
                    depth, certificate_dir):
    """Is the product of the model's components nonblocking?"""
    opts = {"components": list(components)} if components else {}
    if params:
        opts["params"] = {k: str(v) for k, v in params.items()}
    _single("nonblocking", model, opts, json_out, limit_states, timeout, quiet, states_mode, stop_early, engine, depth,
            certificate_dir)


@command("controllable")
@click.argument("model", type=click.Path(path_type=Path))
@click.option("--plants", multiple=True, help="Plant names or globs (default: every plant).")
@click.option("--specs", multiple=True, help="Specification names or globs (default: every spec and supervisor).")
@click.option("--stop-early", is_flag=True, help="Stop at the first counterexample (state counts partial).")
@param_options
@JSON_OPT
@_common_limits
@_engine_opts
def controllable_cmd(model, plants, specs, stop_early, params, json_out, limit_states, timeout, quiet, states_mode, engine, depth, certificate_dir):
    """Are the model's specifications controllable with respect to its plants?"""
    opts = {"params": {k: str(v) for k, v in params.items()}} if params else {}
    if plants:
        opts["plants"] = list(plants)
    if specs:
        opts["specs"] = list(specs)
    _single("controllable", model, opts, json_out, limit_states, timeout, quiet, states_mode, stop_early, engine, depth, certificate_dir)


@command("stats")
@click.argument("model", type=click.Path(path_type=Path))
@click.option("--local", "local", is_flag=True, help="Also the local modular figures of every specification.")
@click.option("--json", "as_json", is_flag=True, help="JSON output.")
@param_options
def stats_cmd(model, local, as_json, params):
    """States and transitions of every automaton (and, with --local, of E, G_loc, K, S)."""
    m = load_model(model, params=params)
    autos = [
        {"name": a.name, "kind": a.kind.value, "states": a.n_states, "transitions": a.n_transitions, "events": a.n_events}
        for a in m.components
    ]
    doc = {"model": str(model), "automata": autos}
    if local:
        from ..explicit.modular import local_modular_synthesis

        doc["local"] = [loc.to_json() for loc in local_modular_synthesis(m.plants, m.specifications)]
    if as_json:
        click.echo(json_dumps(doc, indent=2))
        return
    click.echo(
        table(
            ["automaton", "kind", "states", "transitions", "events"],
            [[a["name"], a["kind"], f"{a['states']:,}", f"{a['transitions']:,}", f"{a['events']:,}"] for a in autos],
            right=[2, 3, 4],
        )
    )
    if local:
        fig = lambda p: f"{p[0]}/{p[1]}"  # noqa: E731
        click.echo("")
        click.echo(
            table(
                ["spec", "E", "G_loc", "K", "S", "controllable", "nonblocking", "local plants"],
                [
                    [r["spec"], fig(r["E"]), fig(r["G_loc"]), fig(r["K"]), fig(r["S"]), "yes" if r["controllable"] else "NO", "yes" if r["nonblocking"] else "NO", " ".join(r["plants"])]
                    for r in doc["local"]
                ],
            )
        )
