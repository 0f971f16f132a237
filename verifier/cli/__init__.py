"""Command-line interface (click).

Exit codes, for every command: 0 every check holds, 1 a check fails, 2 bad
input or internal error, 3 unknown (a bound, limit or timeout was reached, or
memory ran out; never 1), 4 mismatch (every check holds, a figure differs from its
``expect``), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM).
Commands live in small modules (``cli/*.py``); this module defines the group,
the shared error handling and :data:`COMMANDS`, the static table of every
command: its name, where it lives (``"module:attribute"``) and its short help.

Design note: lazy commands
--------------------------
A command module is imported only when its command runs (or when its own
``--help`` is asked for), so ``verifier --version`` loads no engine and
``verifier nonblocking`` does not load the SAT, mission or report packages:
start-up was 0.6 s of imports before.  ``verifier --help`` lists every
command from the table alone (the short help is kept there; a test holds it
equal to the first line of each command's docstring).  Adding a command:
write it in a module of this package with ``@command("name")`` (or
``@group("name")``) and add one line to :data:`COMMANDS`
(``"name": ("verifier.cli.module:function", "first docstring line")``); a
test fails until both agree.

Design note: every failure is a clean exit
-----------------------------------------
:meth:`_Group.invoke` runs every command and turns whatever escapes it into
one line on stderr and an exit code, never a traceback:

* :class:`verifier.errors.VerifierError` (bad input, an unwritable output):
  ``error: <message>``, exit 2;
* ``MemoryError`` (NumPy's ``_ArrayMemoryError`` included; the engines' own
  guard, :class:`verifier.resources.Limits`, normally stops them earlier with
  ``unknown``): ``unknown: out of memory (...)`` with the peak memory and the
  process's limits, exit 3;
* ``OSError`` (a file the command reads or writes): ``error: <file>: <reason>``,
  exit 2;
* Ctrl-C (``KeyboardInterrupt``): ``interrupted``, exit 130; SIGTERM (a
  handler installed for the command's duration raises :class:`Terminated`):
  ``interrupted``, exit 143.  Files are written atomically
  (:mod:`verifier.fileio`), so an interrupted run leaves no partial file;
* a closed stdout (``verifier ... | head``): no message, exit 141 (what
  SIGPIPE gives a shell tool);
* anything else is a bug: ``internal error: <type>: <message> (run with
  --debug for the traceback)``, exit 2.

``verifier --debug COMMAND ...`` (or ``VERIFIER_DEBUG=1``) prints the
traceback before the line.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
import threading

import click

from .. import __version__
from ..errors import VerifierError

EXIT_PASS, EXIT_FAIL, EXIT_ERROR, EXIT_UNKNOWN, EXIT_MISMATCH = 0, 1, 2, 3, 4
EXIT_INTERRUPTED, EXIT_TERMINATED, EXIT_BROKEN_PIPE = 130, 143, 141

_JSON_HINT = "--json prints the JSON on stdout; write it to a file with --json-out FILE (or --json=FILE)"


class Terminated(BaseException):
    """Raised in the main thread when SIGTERM arrives (a :class:`BaseException`, like
    ``KeyboardInterrupt``, so that ``except Exception`` in the engines does not swallow it)."""


#: Set by the SIGTERM handler: a library that swallows every exception (a bare ``except:`` around an
#: optional import) may eat the :class:`Terminated` it raises, and a terminated run must not exit 0.
_TERMINATED = threading.Event()


def _on_sigterm(signum, frame):
    _TERMINATED.set()
    raise Terminated()


#: The same for Ctrl-C (the handler is Python's own, plus this flag).
_INTERRUPTED = threading.Event()


def _on_sigint(signum, frame):
    _INTERRUPTED.set()
    raise KeyboardInterrupt


def _print_traceback() -> None:
    """The traceback of the exception being handled, on stderr (``--debug``)."""
    import traceback  # only with --debug: not loaded at start-up

    traceback.print_exc(file=sys.stderr)


def _debug(ctx) -> bool:
    root = ctx.find_root()
    return bool(root.params.get("debug")) or os.environ.get("VERIFIER_DEBUG", "") not in ("", "0")


def _out_of_memory(exc: BaseException) -> str:
    from ..resources import memory_limits, peak_rss_bytes

    parts = []
    detail = str(exc).strip()
    if detail:
        parts.append(detail)
    peak = peak_rss_bytes()
    if peak:
        parts.append(f"peak resident memory {peak / 2**20:,.0f} MiB")
    for name, value in memory_limits().items():
        parts.append(f"{name} {value / 2**20:,.0f} MiB")
    return "unknown: out of memory" + (f" ({'; '.join(parts)})" if parts else "")


def _os_error(exc: OSError) -> str:
    where = exc.filename if exc.filename is not None else None
    why = exc.strerror or str(exc)
    return f"error: {where}: {why}" if where is not None else f"error: {why}"


def _quiet_stdout() -> None:
    """After a broken pipe: point stdout at /dev/null so the interpreter's final flush stays silent."""
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, ValueError):
        pass


class _Command(click.Command):
    """A command whose ``--json`` is a flag (stdout) beside ``--json-out FILE``.

    ``--json=FILE`` is read as ``--json-out FILE`` and ``--json -`` as
    ``--json``, so the file form is never ambiguous: ``verifier check
    --json a.toml b.toml`` is a usage error, not a report written over
    ``a.toml``.
    """

    def _json_flag(self) -> bool:
        opts = {o: p for p in self.params for o in getattr(p, "opts", [])}
        p = opts.get("--json")
        return p is not None and "--json-out" in opts and getattr(p, "is_flag", False)

    def parse_args(self, ctx, args):
        if self._json_flag():
            out, i = [], 0
            while i < len(args):
                a = args[i]
                if a == "--":
                    out += args[i:]
                    break
                if a.startswith("--json="):
                    v = a[len("--json="):]
                    out += ["--json"] if v == "-" else ["--json-out", v]
                elif a == "--json" and i + 1 < len(args) and args[i + 1] == "-":
                    out.append("--json")
                    i += 1
                else:
                    out.append(a)
                i += 1
            try:
                return super().parse_args(ctx, out)
            except click.UsageError as exc:
                if "--json" in args and _JSON_HINT not in exc.message:
                    exc.message += f" ({_JSON_HINT})"
                raise
        return super().parse_args(ctx, args)


class LazyGroup(click.Group):
    """A click group whose commands are imported on first use, from a static table.

    ``lazy_commands`` maps a command name to ``("package.module:attribute",
    short help)``.  :meth:`get_command` imports the module and takes the
    attribute (a click command); the help listing uses the table's short help
    without importing anything.  Commands added with :meth:`add_command` (or a
    module's ``@main.command``) are found as in a plain group.
    """

    command_class = _Command

    def __init__(self, *args, lazy_commands: dict[str, tuple[str, str]] | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.lazy_commands = dict(lazy_commands or {})

    def list_commands(self, ctx):
        return sorted(set(super().list_commands(ctx)) | set(self.lazy_commands))

    def get_command(self, ctx, cmd_name):
        cmd = super().get_command(ctx, cmd_name)
        if cmd is None and cmd_name in self.lazy_commands:
            cmd = self.load(cmd_name)
        return cmd

    def load(self, cmd_name: str) -> click.Command:
        """Import the command ``cmd_name`` of the table (once) and return it."""
        target = self.lazy_commands[cmd_name][0]
        module, _, attr = target.partition(":")
        cmd = getattr(importlib.import_module(module), attr)
        if not isinstance(cmd, click.Command):  # pragma: no cover - a wrong table entry
            raise TypeError(f"{target} is not a click command")
        self.commands[cmd_name] = cmd
        return cmd

    def format_commands(self, ctx, formatter):
        rows = []
        for name in self.list_commands(ctx):
            if name in self.commands:  # loaded (or added directly): its own help
                cmd = self.commands[name]
            else:
                cmd = click.Command(name, help=self.lazy_commands[name][1])
            if not cmd.hidden:
                rows.append((name, cmd))
        if rows:
            limit = formatter.width - 6 - max(len(name) for name, _ in rows)
            with formatter.section("Commands"):
                formatter.write_dl([(name, cmd.get_short_help_str(limit)) for name, cmd in rows])


def command(name: str, **kwargs):
    """Decorator of a command of :data:`COMMANDS` (the ``--json`` / ``--json-out`` handling included)."""
    return click.command(name, cls=_Command, **kwargs)


def group(name: str, *, lazy_commands: dict[str, tuple[str, str]] | None = None, **kwargs):
    """Decorator of a command group of :data:`COMMANDS` (its own subcommands may be lazy too)."""
    return click.group(name, cls=LazyGroup, lazy_commands=lazy_commands, **kwargs)


class _Group(LazyGroup):
    """Every failure of a command is one line on stderr and an exit code (see the module's note)."""

    def invoke(self, ctx):
        debug = _debug(ctx)
        previous = previous_int = None
        if threading.current_thread() is threading.main_thread():
            try:
                previous = signal.signal(signal.SIGTERM, _on_sigterm)
                if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
                    previous_int = signal.signal(signal.SIGINT, _on_sigint)
            except (ValueError, OSError):
                previous = previous_int = None
        _TERMINATED.clear()
        _INTERRUPTED.clear()
        try:
            out = super().invoke(ctx)
            # an interrupt swallowed on the way (a library's bare ``except:``) still ends the run as one
            if _TERMINATED.is_set():
                raise Terminated()
            if _INTERRUPTED.is_set():
                raise KeyboardInterrupt
            return out
        except (click.exceptions.Exit, SystemExit) as exc:
            code = exc.code if isinstance(exc, SystemExit) else exc.exit_code
            if code not in (EXIT_INTERRUPTED, EXIT_TERMINATED):
                if _TERMINATED.is_set():
                    self._fail(debug, "interrupted", EXIT_TERMINATED)
                if _INTERRUPTED.is_set():
                    self._fail(debug, "interrupted", EXIT_INTERRUPTED)
            raise
        except click.exceptions.Abort:
            self._fail(debug, "interrupted", EXIT_INTERRUPTED)
        except click.ClickException as exc:
            exc.exit_code = EXIT_ERROR
            raise
        except VerifierError as exc:
            self._fail(debug, f"error: {exc}", EXIT_ERROR)
        except KeyboardInterrupt:
            self._fail(debug, "interrupted", EXIT_INTERRUPTED)
        except Terminated:
            self._fail(debug, "interrupted", EXIT_TERMINATED)
        except MemoryError as exc:
            self._fail(debug, _out_of_memory(exc), EXIT_UNKNOWN)
        except BrokenPipeError:  # the reader went away (``verifier ... | head``): quietly, as SIGPIPE would
            _quiet_stdout()
            if debug:
                _print_traceback()
            sys.exit(EXIT_BROKEN_PIPE)
        except OSError as exc:
            self._fail(debug, _os_error(exc), EXIT_ERROR)
        except RecursionError:
            self._fail(debug, "error: an input is nested too deeply to be processed (RecursionError; "
                              "run with --debug for the traceback)", EXIT_ERROR)
        except Exception as exc:  # a bug: one line, the traceback on request
            msg = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            self._fail(debug, f"internal error: {type(exc).__name__}: {msg} (run with --debug for the traceback)"
                       if not debug else f"internal error: {type(exc).__name__}: {msg}", EXIT_ERROR)
        finally:
            for signum, handler in ((signal.SIGTERM, previous), (signal.SIGINT, previous_int)):
                if handler is not None:
                    try:
                        signal.signal(signum, handler)
                    except (ValueError, OSError):
                        pass

    @staticmethod
    def _fail(debug: bool, line: str, code: int):
        if debug:
            _print_traceback()
        try:
            click.echo(line, err=True)
        except OSError:
            pass
        sys.exit(code)


#: every command: name -> ("module:attribute", short help = the first line of its docstring)
COMMANDS: dict[str, tuple[str, str]] = {
    "check": ("verifier.cli.model:check_cmd", "Run the checks of a property file (TOML) and report one row per check."),
    "nonblocking": ("verifier.cli.model:nonblocking_cmd", "Is the product of the model's components nonblocking?"),
    "controllable": ("verifier.cli.model:controllable_cmd", "Are the model's specifications controllable with respect to its plants?"),
    "stats": ("verifier.cli.model:stats_cmd", "States and transitions of every automaton (and, with --local, of E, G_loc, K, S)."),
    "synth": ("verifier.cli.synth:synth_cmd", "Synthesise a supervisor of the model's plants for its specifications and write it."),
    "convert": ("verifier.cli.convert:convert_cmd", "Convert the model SOURCE into TARGET (a file, or a folder for one-automaton formats)."),
    "plan": ("verifier.cli.plan:plan_command", "Plan the order of a mission's phases (optimal), or replan with the battery left."),
    "bench": ("verifier.cli.bench:bench_cmd", "Run benchmark suites (default: auv and buffer); each case in a fresh process."),
    "certificate": ("verifier.cli.certificate:certificate_group", "Proof certificates written by the SAT engine (--engine sat)."),
    "simulate": ("verifier.cli.simulate:simulate_command", "Simulate the mission control loop (thesis Table 6.2): scenarios, fault campaigns, replay."),
    "mutate": ("verifier.cli.mutate:mutate_command", "Mutation adequacy: which mistakes of the policy would the property file's mission checks catch?"),
    "mission-check": ("verifier.cli.simulate:mission_check_command", "Run a property file's checks, with every failure group on request (--all-failures)."),
    "diff": ("verifier.cli.report:diff_cmd", "Behavioural difference of two models (files, or git revisions REV:path)."),
    "certify": ("verifier.cli.report:certify_cmd", "Re-run the checks of PROPERTIES and certify them against a baseline certificate."),
    "report": ("verifier.cli.report:report_cmd", "Rebuild the reports of a saved check run (verifier check --json-out FILE), from any directory."),
    "draw": ("verifier.cli.report:draw_cmd", "Draw COMPONENT of MODEL as SVG (marked states: double circles; uncontrollable events: dashed)."),
    "plot": ("verifier.cli.report:plot_cmd", "Plot a simulator scenario: the vehicle's trajectory (surface / under water) and the mode timeline."),
}


@click.group(cls=_Group, lazy_commands=COMMANDS, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="verifier")
@click.option("--debug", is_flag=True, help="Show the Python traceback of an internal error (also VERIFIER_DEBUG=1).")
def main(debug):
    """Verification of supervisory control systems (Waters .wmod models).

    Exit codes: 0 pass, 1 fail, 2 bad input or error, 3 unknown (a limit,
    out of memory), 4 mismatch (a figure differs from its expect), 130
    interrupted, 143 terminated.
    """


def one_blas_thread() -> None:
    """``OPENBLAS_NUM_THREADS=1`` unless set, if NumPy is not imported yet (the ``verifier`` process only).

    NumPy's wheels load OpenBLAS, which starts a worker thread per core at import; the workers spin
    for a while before they sleep, and on this project's 2-core machine that was 40-70 ms of CPU of
    every ``verifier`` run (a third of a 12-state check's start-up, issue 18).  The engines use no
    floating-point BLAS work worth a second thread (the state index and the products are integer
    arrays, which NumPy computes without BLAS), so nothing is slower and every result is the same.
    The setting is inherited by the processes the command starts (bench cases, portfolio engines);
    a value given by the user is kept.
    """
    if "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def run(argv=None) -> None:
    """The ``verifier`` process (the console script and ``python -m verifier``): :data:`main`, then exit.

    CPython remembers a ``KeyboardInterrupt`` that left code run from a string
    (``exec`` of the methods a dataclass generates while a module is imported)
    and, at exit, kills the process with SIGINT whatever status was asked: a
    Ctrl-C during a command's imports would end with -2, not 130.  So the
    interrupted statuses (130, 143) leave through ``os._exit`` once the output
    is flushed; every ``finally`` (temporary files, a cluster) has run by then.

    Before NumPy is imported, the process asks OpenBLAS for one thread
    (:func:`one_blas_thread`).
    """
    one_blas_thread()
    try:
        main(args=argv)
    except SystemExit as exc:
        if exc.code in (EXIT_INTERRUPTED, EXIT_TERMINATED):
            for stream in (sys.stdout, sys.stderr):
                try:
                    stream.flush()
                except (OSError, ValueError):
                    pass
            os._exit(exc.code)
        raise


if __name__ == "__main__":  # python -m verifier.cli
    run()
