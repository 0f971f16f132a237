"""CLI commands for people and CI: ``diff``, ``certify``, ``certificate audit``, ``draw``, ``plot``.

Design note
-----------
Thin layers over :mod:`verifier.explicit.diff`, :mod:`verifier.checks.certify`,
:mod:`verifier.report.draw` and :mod:`verifier.report`; only this module prints.
Exit codes as everywhere (:mod:`verifier.cli`): 0 pass / certified / valid,
1 fail (behaviour changed, a verdict got worse, an invalid certificate),
2 bad input or error, 3 unknown (a limit left the diff or a check undecided).

The ``certificate`` group belongs to :mod:`verifier.cli.certificate` (proof
certificates of the SAT engine, ``certificate verify``); its ``audit``
subcommand is :func:`audit_cmd` here, listed in that group's table.
"""

from __future__ import annotations

import contextlib
import shutil
import sys
import tempfile
import time
from pathlib import Path

import click

from . import EXIT_ERROR, EXIT_FAIL, EXIT_PASS, EXIT_UNKNOWN, command
from .options import (cluster_note, emit_json, execution_of, execution_options, json_options, markdown_mode,
                      markdown_options, refuse, spec_inputs)
from ..checks.certify import DEFAULT_LOCK_TIMEOUT
from ..fileio import OutputError, write_text_atomic
from ..resources import Limits
from ..report.render import ProgressPrinter
from ..formats.text import exists, is_file, json_dumps

__all__ = ["diff_cmd", "certify_cmd", "audit_cmd", "draw_cmd", "plot_cmd", "report_cmd", "format_diff"]


def _progress(quiet: bool) -> ProgressPrinter:
    return ProgressPrinter.for_terminal(sys.stderr, quiet=quiet)


def _limits(limit_states, timeout) -> Limits:
    return Limits.with_timeout(timeout, max_states=limit_states)


def _limit_options(f):
    f = click.option("--limit-states", type=click.IntRange(min=1), default=None, help="Stop (exit 3) beyond this many states.")(f)
    f = click.option("--timeout", type=click.FloatRange(min=0, min_open=True), default=None, help="Seconds before giving up (exit 3).")(f)
    f = click.option("--quiet", "-q", is_flag=True, help="No progress on stderr.")(f)
    return f


# -- diff ---------------------------------------------------------------------------------------


def format_diff(d, old_loop=None, new_loop=None, *, max_events: int = 20) -> str:
    """A :class:`verifier.explicit.diff.ModelDiff` as text (witnesses as step tables when the loops are given)."""
    from ..explicit.diff import NEW, witness_steps

    lines = [f"old: {d.old}", f"new: {d.new}", f"summary: {d.summary}"]
    if d.components:
        lines.append("")
        lines.append("components:")
        for c in d.components:
            lines.append(f"  {c.change:<8} {c.name} ({c.kind})" + (": " + "; ".join(c.changes) if c.changes else ""))
    for e, a, b in d.event_kinds:
        lines.append(f"  event {e}: {a} -> {b}")
    lines.append("")
    lines.append(f"joint closed loop explored: {d.joint_states:,} states, {d.joint_transitions:,} transitions ({d.seconds:.2f} s)" + ("" if d.complete else f" -- INCOMPLETE: {d.reason}"))
    if not d.witnesses:
        lines.append("L and Lm are the same on both sides" + ("" if d.complete else " (as far as explored)"))
    for w in d.witnesses:
        other = "old" if w.only_in == NEW else "new"
        lines.append("")
        lines.append(f"witness: a string in {w.language}({w.only_in}) and not in {w.language}({other}), {len(w.events)} events:")
        lines.append("  " + (" ".join(w.events) or "(empty string)"))
        lines.append(f"  {w.reason}; replayed on both models: {'yes' if w.replayed else 'NO'}")
        loop = new_loop if w.only_in == NEW else old_loop
        if loop is not None:
            for i, (ev, ch) in enumerate(witness_steps(loop, w.events), 1):
                mark = "  <-- " + other + " cannot" if w.blocked_at is not None and i - 1 == w.blocked_at else ""
                lines.append(f"  {i:>4}  {ev:<14} " + " ".join(f"{k}={v}" for k, v in ch.items()) + mark)
    if d.events:
        lines.append("")
        lines.append("events newly enabled / disabled in reachable situations (joint states after a common string):")
        for e in d.events[:max_events]:
            lines.append(f"  {e.event:<14} {e.change:<8} in {e.situations:>9,} situation(s); blocked on the other side by " + ", ".join(e.to_json()["blocked_by"][:3]))
            lines.append(f"  {'':<14} e.g. after: {' '.join(e.example[:-1]) or '(start)'}")
        if len(d.events) > max_events:
            lines.append(f"  ... {len(d.events) - max_events} more")
    return "\n".join(lines)


def _materialise(ref: str, tmp: Path) -> Path:
    """A file for ``ref``: the file itself, or ``REV:path`` written from ``git show`` into ``tmp``."""
    from ..formats.refs import git_show
    from ..errors import ModelError

    p = Path(ref)
    if exists(p) or ":" not in ref:
        if not is_file(p):
            raise ModelError("file not found", file=ref)
        return p.resolve()
    out = tmp / f"{len(list(tmp.iterdir()))}-{Path(ref.split(':', 1)[1]).name}"
    out.write_bytes(git_show(ref))
    return out


def _joint_diff(old, new, model, policy, mission, order, limits, prog):
    """``verifier diff`` of two joint systems: OLD and NEW replace the one of model, policy, mission not given."""
    from ..mission.diff import JointSide, diff_joint

    given = {"model": model, "policy": policy, "mission": mission}
    missing = [k for k, v in given.items() if v is None]
    if len(missing) != 1:
        raise click.UsageError("for a joint-system diff give exactly two of --model, --policy and --mission; "
                               "OLD and NEW are then the third (files or REV:path)")
    role = missing[0]
    opts = {} if not order else {"order": [order]}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        base = {k: _materialise(v, tmp) for k, v in given.items() if v is not None}
        sides = []
        for ref in (old, new):
            files = dict(base, **{role: _materialise(ref, tmp)})
            sides.append(JointSide(files["model"], files["policy"], files["mission"], opts,
                                   f"{ref} ({role}; joint system with {', '.join(f'{k} {given[k]}' for k in base)})"))
        return diff_joint(sides[0], sides[1], limits=limits, progress=prog)


@command("diff")
@click.argument("old")
@click.argument("new")
@click.option("--model", "model_ref", default=None, help="Joint-system diff: the model (OLD and NEW are then policies or missions).")
@click.option("--policy", "policy_ref", default=None, help="Joint-system diff: the mission-manager policy.")
@click.option("--mission", "mission_ref", default=None, help="Joint-system diff: the mission file.")
@click.option("--order", default=None, help="Joint-system diff: the phase order, e.g. 4,1,2,3 (default: optimal).")
@json_options
@_limit_options
def diff_cmd(old, new, model_ref, policy_ref, mission_ref, order, json_out, limit_states, timeout, quiet):
    """Behavioural difference of two models (files, or git revisions REV:path).

    Components added, removed and changed; shortest strings of L(S/G) and
    Lm(S/G) that one side has and the other has not, both directions; events
    newly enabled or disabled in reachable situations.  Exit 0 same
    behaviour, 1 behaviour changed, 2 bad input, 3 incomplete (a limit).

    With two of --model, --policy, --mission, OLD and NEW are the third and
    the two joint systems plants || supervisors || mission manager are
    compared (L: what the controlled system can do, Lm: the runs that end
    the mission); every witness is replayed by the reference simulator.
    """
    from ..explicit.diff import closed_loop, diff_models
    from ..formats.refs import load_model_ref

    refuse({"--json-out": json_out}, [(role, Path(ref)) for role, ref in
                                      (("OLD", old), ("NEW", new), ("--model", model_ref), ("--policy", policy_ref), ("--mission", mission_ref))
                                      if ref is not None and Path(ref).exists()])
    prog = _progress(quiet or json_out is not None)
    if model_ref or policy_ref or mission_ref:
        d, lo, ln = _joint_diff(old, new, model_ref, policy_ref, mission_ref, order, _limits(limit_states, timeout), prog)
        loops = (lo, ln)
    else:
        mo, mn = load_model_ref(old), load_model_ref(new)
        d = diff_models(mo, mn, limits=_limits(limit_states, timeout), progress=prog, old_label=old, new_label=new)
        loops = None
    prog.clear()
    code = EXIT_FAIL if d.behaviour_changed else (EXIT_UNKNOWN if not d.complete else EXIT_PASS)
    if json_out is not None:
        emit_json(dict(d.to_json(), exit_code=code), json_out)
    if json_out != "-":
        click.echo(format_diff(d, *(loops or (closed_loop(mo), closed_loop(mn)))))
    sys.exit(code)


# -- certify ------------------------------------------------------------------------------------


def _run_checks(pf, limits_factory, prog, certificate_dir=None, cluster=None):
    """Run the checks of ``pf``; ``cluster``: ``(execution, limit_states, timeout, quiet)`` to run them as jobs
    of a Dask cluster (:mod:`verifier.cluster`), else in this process."""
    from ..checks.outcome import Context, exit_code
    from ..checks.registry import run_check
    from ..resources import peak_rss_bytes

    outcomes = []
    t0 = time.monotonic()
    peak = None
    if cluster is not None:
        from ..cluster.jobs import ContextRecipe, checks_on_cluster

        execution, limit_states, timeout, quiet = cluster
        cluster_note(execution, f"{len(pf.checks)} check(s)", quiet)
        recipe = ContextRecipe(limit_timeout=timeout, max_states=limit_states,
                               certificate_dir=None if certificate_dir is None else str(certificate_dir))
        done = [0]

        def finished(i, o):
            done[0] += 1
            prog.begin(done[0], len(pf.checks), f"{o.spec.name} finished")

        try:
            outcomes, peak = checks_on_cluster(execution, pf.checks, recipe, finished)
        finally:
            prog.clear()
    else:
        for i, spec in enumerate(pf.checks, 1):
            prog.begin(i, len(pf.checks), spec.name)
            out = run_check(spec, Context(limits=limits_factory(), progress=prog, certificate_dir=certificate_dir))
            prog.clear()
            outcomes.append(out)
    code = exit_code(outcomes)
    doc = {
        "properties": str(pf.path),
        "checks": [o.to_json(states="changed") for o in outcomes],
        "seconds": round(time.monotonic() - t0, 3),
        "peak_memory_bytes": peak_rss_bytes() if peak is None else peak,
        "exit_code": code,
    }
    return outcomes, doc


def _print_comparison(cmp, loops, base: Path) -> None:
    from ..report.render import table
    from ..report.doc import display_path

    rows = [[c.name, c.old or "-", c.new or "-", c.status.upper() if c.status in ("worse", "removed", "undecided") else c.status,
             c.figures] for c in cmp.checks]
    # figures are their own category: a changed state count is not a verdict change
    click.echo(table(["check", "baseline", "now", "verdict", "figures changed"], rows))
    for c in cmp.checks:
        if c.status in ("worse", "undecided") and c.message:
            click.echo(f"{c.name}: {c.new}: {c.message}")
    for m in cmp.models:
        click.echo("")
        if m.kind == "joint":
            if m.identical:
                click.echo(f"{m.path}: model, policy and mission identical to the certified copies ({m.baseline_copy})")
            else:
                click.echo(f"{m.path} vs the certified copies ({m.baseline_copy}; {m.note}):")
                old_loop, new_loop = m.loops or (None, None)
                click.echo("  " + format_diff(m.diff, old_loop, new_loop).replace("\n", "\n  "))
            continue
        shown = display_path(base / m.path)
        copy = display_path(base / m.baseline_copy) if m.baseline_copy else None
        if m.identical:
            click.echo(f"model {shown}: identical to the certified copy {copy}" + (f" ({m.note})" if m.note else ""))
        elif m.diff is None:
            click.echo(f"model {shown}: {m.note}")
        else:
            click.echo(f"model {shown} vs the certified copy {copy}" + (f" ({m.note})" if m.note else "") + ":")
            old_loop, new_loop = loops.get(m.path, (None, None))
            click.echo("  " + format_diff(m.diff, old_loop, new_loop).replace("\n", "\n  "))
    for n in cmp.notes:
        click.echo(f"note: {n}")


@command("certify")
@click.argument("properties", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--baseline", required=True, type=click.Path(dir_okay=False, path_type=Path), help="The baseline certificate, e.g. reports/auv/certificate.json.")
@click.option("--accept", is_flag=True, help="Accept behaviour changes and removed checks (a worse verdict is never accepted).")
@click.option("--write", "write_", is_flag=True, help="Write (or update) the baseline: certificate, model copies, HTML report (as one unit, under a lock).")
@click.option("--json", "--json-out", "json_out", type=click.Path(dir_okay=False, path_type=Path), default=None, metavar="FILE", help="Write the comparison as JSON to FILE.")
@markdown_options
@click.option("--html", "html_dir", type=click.Path(file_okay=False, path_type=Path), default=None, help="Write the HTML report of this run (with the behaviour diff) to DIR/index.html.")
@click.option("--lock-timeout", type=click.FloatRange(min=0), default=DEFAULT_LOCK_TIMEOUT, show_default=True,
              help="With --write: seconds to wait while another writer holds the baseline's lock (then exit 2).")
@_limit_options
@execution_options
def certify_cmd(properties, baseline, accept, write_, json_out, markdown, markdown_append, html_dir, lock_timeout, limit_states, timeout, quiet, workers, scheduler):
    """Re-run the checks of PROPERTIES and certify them against a baseline certificate.

    Not certified (exit 1) when a verdict got worse, or -- without --accept --
    when a check is gone or a model's closed-loop behaviour changed (the
    witnesses are printed).  Undecided (exit 3) when a limit left a check
    unknown or stopped a behaviour diff.  Changed figures (states,
    transitions) are reported, never a regression.  --write stores the new
    baseline when certified (or when there is no baseline yet): the whole
    folder is replaced as one unit, and two writers of one baseline run one
    after the other (the second waits up to --lock-timeout seconds).  Exit 2
    on bad input or when a check errors on a new baseline.
    """
    from ..checks.certify import baseline_lock
    from ..formats.properties import load_properties

    markdown, md_append = markdown_mode(markdown, markdown_append)
    pf = load_properties(properties)
    execution = execution_of(workers, scheduler, pf)
    cluster = (execution, limit_states, timeout, quiet) if execution.distributed else None
    outputs = {"--json": json_out, ("--markdown-append" if markdown_append else "--markdown"): markdown,
               "--html": None if html_dir is None else Path(html_dir) / "index.html"}
    if write_:
        outputs["--write (the baseline's report)"] = baseline.parent / "index.html"
    inputs = [("property file", properties), ("baseline", baseline)] + spec_inputs(pf.checks)
    refuse(outputs, inputs)
    lock = contextlib.nullcontext()
    if write_:
        try:
            baseline.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{baseline.parent}: cannot create the baseline folder: {exc.strerror or exc}") from None

        def waiting(path, pid):
            if not quiet:
                who = f" (pid {pid})" if pid else ""
                click.echo(f"waiting for {path}: another writer{who} is updating {baseline} (at most {lock_timeout:g} s)", err=True)

        lock = baseline_lock(baseline, timeout=lock_timeout, on_wait=waiting)
    with lock:  # held from reading the baseline to writing the new one: writers never interleave
        _certify_locked(pf, properties, baseline, accept, write_, json_out, markdown, md_append, html_dir, limit_states, timeout, quiet, outputs, inputs, cluster)


def _certify_locked(pf, properties, baseline, accept, write_, json_out, markdown, md_append, html_dir, limit_states, timeout, quiet, outputs, inputs, cluster=None):
    from ..checks.certify import load_baseline

    have = baseline.is_file()
    base_doc = load_baseline(baseline) if have else None
    if not have and not write_:
        click.echo(f"error: no baseline at {baseline}; create it with --write", err=True)
        sys.exit(EXIT_ERROR)
    if base_doc is not None:  # the certified copies are inputs too
        copies = [(f"certified copy ({m.get('path')})", baseline.parent / str(m.get("copy")))
                  for m in list(base_doc.get("models", [])) + list(base_doc.get("inputs", [])) if isinstance(m, dict)]
        refuse(outputs, inputs + copies)
    prog = _progress(quiet)
    # SAT-engine proofs are written here, then copied next to the baseline (proofs/) by --write
    proofs = tempfile.mkdtemp(prefix="verifier-proofs-")
    try:
        _certify(pf, properties, baseline, base_doc, accept, write_, json_out, markdown, md_append, html_dir, limit_states, timeout, prog, proofs, cluster)
    finally:
        shutil.rmtree(proofs, ignore_errors=True)


def _certify(pf, properties, baseline, base_doc, accept, write_, json_out, markdown, md_append, html_dir, limit_states, timeout, prog, proofs, cluster=None):
    from ..checks.certify import build_certificate, compare, write_baseline
    from ..explicit.diff import closed_loop
    from ..formats.refs import load_model_ref
    from ..report import html_page, write_html, write_markdown

    outcomes, doc = _run_checks(pf, lambda: _limits(limit_states, timeout), prog, certificate_dir=proofs, cluster=cluster)
    current = build_certificate(doc, outcomes, baseline)
    if base_doc is None:
        click.echo(f"no baseline yet: {len(current['checks'])} check(s) run; " + ", ".join(f"{n} {v}" for v, n in current["summary"].items()))
        errors = [c["name"] for c in current["checks"] if c["verdict"] == "error"]
        if errors:
            click.echo(f"not writing a baseline with checks in error: {', '.join(errors)}", err=True)
            sys.exit(EXIT_ERROR)
        write_baseline(current, baseline, report=html_page(doc, outcomes=outcomes, title=f"certified: {properties}"))
        click.echo(f"wrote {baseline} (models copied to {baseline.parent / 'models'}, report {baseline.parent / 'index.html'})")
        sys.exit(EXIT_PASS)
    cmp = compare(base_doc, baseline, current, baseline, accept=accept, limits=_limits(limit_states, timeout), progress=prog)
    prog.clear()
    loops = {}
    for m in cmp.models:
        if m.kind == "model" and m.diff is not None and m.diff.behaviour_changed:
            loops[m.path] = (closed_loop(load_model_ref(baseline.parent / m.baseline_copy)), closed_loop(load_model_ref(baseline.parent / m.path)))
    _print_comparison(cmp, loops, baseline.parent)
    click.echo("")
    if cmp.certified:
        click.echo("CERTIFIED" + (" (changes accepted)" if accept and (cmp.removed or cmp.behaviour_changes) else ""))
    else:
        click.echo("UNDECIDED (a limit was reached):" if cmp.exit_code == EXIT_UNKNOWN else "NOT CERTIFIED:")
        for r in cmp.reasons:
            click.echo(f"  - {r}")
    diffs = [m.diff.to_json() for m in cmp.models if m.diff is not None]
    if json_out:
        write_text_atomic(json_out, json_dumps({"comparison": cmp.to_json(), "run": doc}, indent=1) + "\n")
    if markdown:
        extra = ["", "**" + ("Certified" if cmp.certified else "Not certified") + f"** against `{baseline}`", ""]
        extra += [f"- {r}" for r in cmp.reasons]
        extra += [f"- witness, {w['language']}({w['only_in']}) only: `{' '.join(w['events'])}` ({w['reason']})"
                  for dj in diffs for w in dj["witnesses"]]
        write_markdown(doc, markdown, outcomes=outcomes, append=md_append, extra="\n".join(extra) + "\n")
    if html_dir:
        write_html(doc, html_dir, outcomes=outcomes, title=f"certify: {properties}", diff=diffs)
    if write_:
        if cmp.certified:
            write_baseline(current, baseline, report=html_page(doc, outcomes=outcomes, title=f"certified: {properties}"))
            click.echo(f"updated {baseline}")
        else:
            click.echo(f"not updating {baseline}: not certified", err=True)
    sys.exit(cmp.exit_code)


@command("audit")
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--rerun", is_flag=True, help="Also re-run every check on the certified model copies and compare verdicts and figures.")
@click.option("--json", "as_json", is_flag=True, help="Print the outcome as JSON.")
@click.option("--timeout", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Seconds each counterexample's replay and settlement may take (a livelock not settled in time is undecided).")
def audit_cmd(file, rerun, as_json, timeout):
    """Re-validate a certificate of verifier certify without trusting it.

    Hashes of the certified copies, every counterexample replayed on the
    certified model by the independent checker (a livelock too big for it is
    settled by a search other than the engine that claimed it, as in a check
    run), every proof certificate checked by the SAT engine's validator;
    --rerun re-runs the checks.  Exit 0 valid, 1 invalid, 2 unusable file,
    3 undecided (a claim no search settled within its bounds).
    """
    from ..checks.certify import audit

    a = audit(file, rerun=rerun, timeout=timeout)
    if as_json:
        click.echo(json_dumps(a.to_json(), indent=1))
    else:
        click.echo(f"{file}: {'INVALID' if a.failed else 'UNDECIDED' if a.undecided else 'VALID'}")
        for i in a.items:
            click.echo(f"  {i.status:<7} {i.name}: {i.message}")
    sys.exit(EXIT_FAIL if a.failed else EXIT_UNKNOWN if a.undecided else EXIT_PASS)


# -- pictures -------------------------------------------------------------------------------------


@command("report")
@click.argument("report_json", metavar="JSON", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--junit", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Write a JUnit XML report.")
@click.option("--sarif", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Write a SARIF 2.1.0 log.")
@markdown_options
@click.option("--html", "html_dir", type=click.Path(file_okay=False, path_type=Path), default=None, help="Write a self-contained HTML report, DIR/index.html.")
def report_cmd(report_json, junit, sarif, markdown, markdown_append, html_dir):
    """Rebuild the reports of a saved check run (verifier check --json-out FILE), from any directory.

    The paths the run recorded are resolved against the run's directory as
    the JSON file records it (``root``, relative to the file's own folder), so
    a mission failure still names the policy file and line.  Exit 0 when
    every report was written, 2 on bad input.
    """
    from ..report import write_all
    from ..report.saved import load_report

    markdown, md_append = markdown_mode(markdown, markdown_append)
    if not (junit or sarif or markdown or html_dir):
        raise click.UsageError("nothing to write: give --junit, --sarif, --markdown, --markdown-append or --html")
    refuse({"--junit": junit, "--sarif": sarif, ("--markdown-append" if md_append else "--markdown"): markdown,
            "--html": None if html_dir is None else Path(html_dir) / "index.html"}, [("check report", report_json)])
    doc = load_report(report_json)
    for path in write_all(doc, junit=junit, sarif=sarif, markdown=markdown, html=html_dir, markdown_append=md_append):
        click.echo(f"wrote {path}")
    return EXIT_PASS


@command("draw")
@click.argument("model", type=click.Path(dir_okay=False, path_type=Path))
@click.argument("component")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=None, help="SVG file (default: stdout).")
@click.option("--renderer", type=click.Choice(["auto", "graphviz", "python"]), default="auto", show_default=True, help="Graphviz 'dot' or the built-in layout; auto: Graphviz if installed.")
@click.option("--dot", "as_dot", is_flag=True, help="Write the Graphviz DOT source instead of SVG.")
@click.option("--highlight", multiple=True, metavar="STATE", help="States to highlight (repeatable; the last is outlined as final).")
def draw_cmd(model, component, output, renderer, as_dot, highlight):
    """Draw COMPONENT of MODEL as SVG (marked states: double circles; uncontrollable events: dashed)."""
    from ..formats.io import load_model
    from ..report.draw import Highlight, automaton_svg, graphviz_available, to_dot

    refuse({"-o": output}, [("model", model)])
    m = load_model(model)
    try:
        a = m[component]
    except KeyError:
        names = ", ".join(m.component_names()[:10])
        click.echo(f"error: {model}: no component '{component}' (components: {names}{', ...' if len(m.components) > 10 else ''})", err=True)
        sys.exit(EXIT_ERROR)
    bad = [s for s in highlight if s not in a.states]
    if bad:
        click.echo(f"error: '{component}' has no state {', '.join(bad)}", err=True)
        sys.exit(EXIT_ERROR)
    hl = Highlight(frozenset(highlight), highlight[-1] if highlight else None)
    if as_dot:
        text = to_dot(a, hl)
    else:
        if renderer == "auto" and not graphviz_available():
            click.echo("note: Graphviz ('dot') is not installed; using the built-in layout", err=True)
        text = automaton_svg(a, hl, renderer=renderer)
    if output is None:
        click.echo(text, nl=False)
    else:
        write_text_atomic(output, text)
        click.echo(f"wrote {output}", err=True)
    sys.exit(EXIT_PASS)


@command("plot")
@click.argument("scenario", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), required=True, help="SVG file (or PNG, rendered by headless Chromium).")
@click.option("--seed", type=int, default=None, help="Seed of the run (default: the scenario's).")
def plot_cmd(scenario, output, seed):
    """Plot a simulator scenario: the vehicle's trajectory (surface / under water) and the mode timeline."""
    from ..report.plot import timeline_svg, write_plot
    from ..mission.scenario import load_scenario, run_scenario

    refuse({"-o": output}, [("scenario", scenario)])
    sc = load_scenario(scenario)
    refuse({"-o": output}, [("scenario", scenario)] + [(role, getattr(sc, role, None)) for role in ("model", "policy", "mission")])
    run = run_scenario(sc, seed=seed)
    write_plot(timeline_svg(run, title=f"scenario {getattr(sc, 'name', scenario.stem)}"), output)
    click.echo(f"wrote {output} ({run.outcome} after {len(run.steps)} events)", err=True)
    sys.exit(EXIT_PASS)
