"""Options shared by the commands that write files: ``--json`` / ``--json-out``, Markdown appends, outputs vs inputs.

Design note
-----------
* ``--json`` is a flag: the JSON document on stdout.  ``--json-out FILE``
  (also spelled ``--json=FILE``; ``-`` is stdout) writes it to a file.  The
  old optional-value form ``--json [FILE]`` read the next word as the file,
  so ``verifier check --json a.toml b.toml`` wrote the report over the
  property file ``a.toml``; now that is a usage error.  (The rewriting of
  ``--json=FILE`` happens in :class:`verifier.cli._Command`.)
* :func:`markdown_mode`: a Markdown summary replaces its file, except with
  ``--markdown-append FILE`` or when the file is ``$GITHUB_STEP_SUMMARY``
  (which CI steps append to): then the summary is appended as one block.
* :func:`refuse` wraps :func:`verifier.fileio.refuse_inputs`: every command
  with an output option calls it with its outputs and its inputs before it
  runs, and an output that is an input of the run is refused (exit 2).
* :func:`emit_json` writes a JSON document to stdout or, atomically, to a file.
* :func:`execution_options` adds ``--workers N`` / ``--scheduler ADDRESS`` to
  the commands that run many independent jobs (:mod:`verifier.cluster`);
  :func:`execution_of` resolves them with ``VERIFIER_SCHEDULER`` and the
  property file's ``[execution]`` table.  Without any of them the command
  runs in its own process, as before; Dask is imported only when a cluster
  is used.

Only :mod:`verifier.cli` modules use this; it prints nothing itself except
:func:`emit_json`'s document.
"""

from __future__ import annotations

import functools

import os
from collections.abc import Iterable
from pathlib import Path

import click

from ..formats.text import json_dumps
from ..fileio import refuse_inputs, same_file, write_text_atomic

__all__ = ["json_options", "param_options", "emit_json", "markdown_options", "markdown_mode", "refuse", "spec_inputs",
           "execution_options", "execution_of", "cluster_note"]


def json_options(f):
    """Add ``--json`` (flag: stdout) and ``--json-out FILE``; the command receives ``json_out``:
    None (no JSON), ``"-"`` (stdout) or the file path."""

    @functools.wraps(f)
    def wrapper(*args, json_flag=False, json_file=None, **kw):
        if json_flag and json_file is not None and json_file != "-":
            raise click.UsageError("give --json (JSON on stdout) or --json-out FILE, not both")
        kw["json_out"] = json_file if json_file is not None else ("-" if json_flag else None)
        return f(*args, **kw)

    wrapper = click.option(
        "--json-out", "json_file", type=click.Path(dir_okay=False, allow_dash=True), default=None, metavar="FILE",
        help="Write the JSON document to FILE (atomically; '-' is stdout; also --json=FILE).")(wrapper)
    wrapper = click.option("--json", "json_flag", is_flag=True, help="Print the JSON document on stdout.")(wrapper)
    return wrapper


def param_options(f):
    """Add ``--param NAME=VALUE`` (repeatable): a Waters module's parameters in place of their defaults.

    The command receives ``params``: None, or a dict name -> int or
    :class:`~verifier.formats.wmod_expr.IntRange` (a malformed pair is a usage
    error, exit 2; a name the module does not declare as a parameter is the
    model's error, naming the file and the constant)."""

    def parse(ctx, param, value):
        from ..formats.wmod_compile import parse_params

        try:
            return parse_params(value) or None
        except ValueError as exc:
            raise click.BadParameter(str(exc)) from None

    return click.option("--param", "params", multiple=True, callback=parse, metavar="NAME=VALUE",
                        help="Set a parameter of the Waters module (repeatable), e.g. --param N=20 for tline_N.")(f)


def emit_json(doc, target) -> None:
    """``doc`` as indented JSON on stdout (``target`` None or ``-``) or written atomically to ``target``."""
    text = json_dumps(doc, indent=2)
    if target in (None, "-"):
        click.echo(text)
    else:
        write_text_atomic(target, text + "\n")


def markdown_options(f):
    """Add ``--markdown FILE`` (replace; append when FILE is $GITHUB_STEP_SUMMARY) and ``--markdown-append FILE``."""
    f = click.option(
        "--markdown-append", "markdown_append", type=click.Path(dir_okay=False, path_type=Path), default=None,
        metavar="FILE", help="Append the Markdown summary to FILE as one block (CI job summaries).")(f)
    f = click.option(
        "--markdown", type=click.Path(dir_okay=False, path_type=Path), default=None, metavar="FILE",
        help="Write a Markdown summary to FILE (appended when FILE is $GITHUB_STEP_SUMMARY).")(f)
    return f


def markdown_mode(markdown: Path | None, markdown_append: Path | None) -> tuple[Path | None, bool]:
    """``(file, append)`` of the two Markdown options."""
    if markdown is not None and markdown_append is not None:
        raise click.UsageError("give --markdown FILE or --markdown-append FILE, not both")
    if markdown_append is not None:
        return markdown_append, True
    if markdown is None:
        return None, False
    summary = os.environ.get("GITHUB_STEP_SUMMARY")
    return markdown, bool(summary) and same_file(markdown, summary)


def spec_inputs(specs) -> list[tuple[str, Path]]:
    """The input files of check specifications: each model and each file option (policy, mission, ...).

    The mission layer (30-40 ms of imports) is loaded for a mission check only: for a check of
    another kind, :func:`verifier.mission.setup.check_input_files` is the spec's own file options.
    """
    from ..formats.properties import MISSION_KIND_KEYS

    out = []
    for sp in specs:
        out.append(("model", Path(sp.model)))
        try:
            if sp.kind in MISSION_KIND_KEYS:
                from ..mission.setup import check_input_files

                files = check_input_files(sp)
            else:
                files = sp.input_files()
        except (AttributeError, TypeError, ValueError):
            files = {}
        out += [(role, Path(p)) for role, p in files.items()]
    return out


#: Options whose writers create missing folders (the report writers, the baseline).
MAKES_FOLDERS = frozenset({"--junit", "--sarif", "--markdown", "--markdown-append", "--html", "--write (the baseline's report)"})


def refuse(outputs: dict, inputs: Iterable[tuple[str, object]]) -> None:
    """Before a run: refuse (exit 2, via :class:`verifier.fileio.OutputError`) an output that is an
    input of the run, two outputs to one file, an output that is a directory or lacks its folder."""
    refuse_inputs(outputs, [(role, p) for role, p in inputs if p is not None], makes_folders=MAKES_FOLDERS)


def execution_options(f):
    """Add ``--workers N``, ``--scheduler ADDRESS`` and ``--worker-memory SIZE``; the command receives
    ``workers`` and ``scheduler`` (resolve them with :func:`execution_of`, which reads ``--worker-memory``
    from the click context)."""
    f = click.option(
        "--scheduler", default=None, metavar="ADDRESS",
        help="Run the jobs on the Dask cluster whose scheduler is at ADDRESS (also VERIFIER_SCHEDULER; "
             "needs verifier[cluster]).")(f)
    f = click.option(
        "--worker-memory", default=None, metavar="SIZE", expose_value=False, callback=_worker_memory,
        help="Memory limit of each worker of the local cluster (--workers N), e.g. 2GiB; a check past it is "
             "'unknown'.  The workers of --scheduler have their own (dask worker --memory-limit).")(f)
    f = click.option(
        "--workers", type=click.IntRange(min=0), default=None, metavar="N",
        help="Run the jobs on a local Dask cluster of N worker processes started for the command "
             "(0: in this process; needs verifier[cluster]).")(f)
    return f


def _worker_memory(ctx, param, value):
    """``--worker-memory``: parsed, and kept in the context for :func:`execution_of` (no command parameter)."""
    if value is None:
        return None
    from ..cluster.execution import parse_size

    try:
        ctx.meta["verifier.worker_memory"] = parse_size(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc), param_hint="--worker-memory") from None
    return None


def execution_of(workers, scheduler, properties=None):
    """The :class:`verifier.cluster.execution.Execution` of a command: ``--workers``/``--scheduler``, else
    ``VERIFIER_SCHEDULER``, else the property file's ``[execution]`` (``properties``: a loaded property file)."""
    from ..cluster.execution import resolve_execution

    if workers is not None and scheduler is not None:
        raise click.UsageError("give --workers N (a local cluster) or --scheduler ADDRESS (an existing one), not both")
    table = getattr(properties, "execution", None) if properties is not None else None
    name = str(properties.path) if properties is not None else None
    execution = resolve_execution(workers, scheduler, file=table, file_name=name)
    ctx = click.get_current_context(silent=True)
    memory = None if ctx is None else ctx.meta.get("verifier.worker_memory")
    if memory is None:
        return execution
    if execution.scheduler:
        raise click.UsageError(f"--worker-memory: the workers of the Dask cluster at {execution.scheduler} "
                               f"({execution.source}) have their own memory limit, the cluster's setting: start "
                               "them with 'dask worker ADDRESS --memory-limit SIZE'")
    if not execution.workers:
        raise click.UsageError("--worker-memory limits the workers of a local cluster: give --workers N too")
    from dataclasses import replace

    return replace(execution, worker_memory=memory)


def cluster_note(execution, what: str, quiet: bool) -> None:
    """One line on stderr saying where the jobs run (nothing with ``quiet``; stdout stays the single process's)."""
    if not quiet:
        click.echo(f"{what} on {execution.describe()}", err=True)
