"""The CLI's lazy command table: complete, truthful help, and a start-up that loads only what a command needs."""

import importlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import click
from click.testing import CliRunner

from conftest import ROOT

from verifier.cli import COMMANDS, LazyGroup, main
from verifier.cli.certificate import SUBCOMMANDS

CLI = ROOT / "verifier" / "cli"


def _load(target: str) -> click.Command:
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)


def _first_line(cmd: click.Command) -> str:
    return (cmd.help or "").strip().splitlines()[0]


def test_table_help_is_each_commands_docstring_first_line():
    for table in (COMMANDS, SUBCOMMANDS):
        for name, (target, short) in table.items():
            cmd = _load(target)
            assert isinstance(cmd, click.Command), target
            assert cmd.name == name, f"{target} is named {cmd.name!r}, the table says {name!r}"
            assert short == _first_line(cmd), f"COMMANDS[{name!r}]: the short help must be {_first_line(cmd)!r}"


def test_every_command_defined_in_the_package_is_in_a_table():
    """A command written in verifier/cli/*.py but missing from the table would never be reachable."""
    defined = set()
    for path in CLI.glob("*.py"):
        defined |= set(re.findall(r'^@(?:command|group|main\.command|main\.group)\("([^"]+)"', path.read_text(), re.M))
    groups = {n for n, (t, _) in COMMANDS.items() if isinstance(_load(t), click.Group)}
    assert groups == {"certificate"}
    assert defined == set(COMMANDS) | set(SUBCOMMANDS)


def test_help_lists_every_command_as_when_all_are_loaded():
    lazy = CliRunner().invoke(main, ["--help"], terminal_width=100)
    assert lazy.exit_code == 0
    eager = LazyGroup(name=main.name, params=main.params, help=main.help, context_settings=main.context_settings)
    for name, (target, _) in COMMANDS.items():
        eager.add_command(_load(target), name)
    loaded = CliRunner().invoke(eager, ["--help"], terminal_width=100)
    assert lazy.output == loaded.output
    for name in COMMANDS:
        assert re.search(rf"^  {re.escape(name)}\s", lazy.output, re.M), name


def test_unknown_command_is_a_usage_error():
    r = CliRunner().invoke(main, ["no-such-command"])
    assert r.exit_code == 2 and "No such command" in r.output


def _modules_after(args: list[str], tmp_path: Path) -> set[str]:
    """The modules a ``verifier ARGS`` process has loaded when it exits (a fresh interpreter)."""
    out = tmp_path / "modules.json"
    code = (
        "import atexit, json, runpy, sys\n"
        f"atexit.register(lambda: open({str(out)!r}, 'w').write(json.dumps(sorted(sys.modules))))\n"
        f"sys.argv = ['verifier', *{args!r}]\n"
        "runpy.run_module('verifier', run_name='__main__', alter_sys=True)\n"
    )
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, timeout=120, check=False)
    return set(json.loads(out.read_text()))


def _tops(modules: set[str]) -> set[str]:
    return {m.split(".")[0] for m in modules}


def test_version_imports_no_engine(tmp_path):
    r = subprocess.run([sys.executable, "-X", "importtime", "-m", "verifier", "--version"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 0 and "version" in r.stdout
    imported = {line.rsplit("|", 1)[-1].strip() for line in r.stderr.splitlines() if line.startswith("import time:")}
    assert not {"numpy", "pysat", "lxml", "scipy"} & _tops(imported)
    assert not {m for m in imported if m.startswith("verifier.") and not m.startswith("verifier.cli")} - {"verifier.errors"}


def test_a_plain_nonblocking_check_loads_no_sat_mission_or_report_writers(tmp_path):
    loaded = _modules_after(["nonblocking", "models/waters/simple/small_factory_2.wmod", "--json"], tmp_path)
    assert "verifier.explicit.nonblocking" in loaded  # (the check did run)
    assert not {"pysat", "scipy", "networkx"} & _tops(loaded)
    heavy = {m for m in loaded if m.startswith(("verifier.sat", "verifier.mission", "verifier.checks.mission",
                                                 "verifier.report.html", "verifier.report.junit",
                                                 "verifier.explicit.synthesis", "verifier.explicit.modular"))}
    assert not heavy, heavy


#: what a nonblocking check of a .wmod file must not load (issue 18, start-up): the readers of the other
#: formats, the modules of the other check kinds, the replay checker (the check passes), and the heavy libraries
NOT_FOR_A_WMOD_CHECK = {
    "verifier.formats.cif", "verifier.formats.faudes", "verifier.formats.tct", "verifier.formats.umdes",
    "verifier.formats.supremica", "verifier.formats.mission", "verifier.formats.policy",
    "verifier.explicit.controllability", "verifier.explicit.invariant", "verifier.explicit.language",
    "verifier.model.predicate", "verifier.model.trace",
}


def test_a_wmod_nonblocking_check_loads_only_the_waters_reader(tmp_path):
    """Every reader imported at start-up was 10-20 ms of a 12-state check; a re-added eager import fails here."""
    loaded = _modules_after(["nonblocking", "models/waters/simple/small_factory_2.wmod", "--json", "-q"], tmp_path)
    assert {"verifier.formats.wmod", "verifier.explicit.nonblocking"} <= loaded  # (the check did run)
    assert not {"pysat", "scipy", "networkx", "dask", "numba"} & _tops(loaded)
    assert not NOT_FOR_A_WMOD_CHECK & loaded, sorted(NOT_FOR_A_WMOD_CHECK & loaded)


def test_a_plain_property_file_loads_no_mission_layer(tmp_path):
    """``verifier check`` of product checks: the input-file list needs the mission layer for mission checks only."""
    props = tmp_path / "small.toml"
    model = ROOT / "models" / "waters" / "simple" / "small_factory_2.wmod"
    props.write_text(f'model = "{model.as_posix()}"\n\n[[check]]\nname = "nb"\nkind = "nonblocking"\n\n'
                     '[[check]]\nname = "ctrl"\nkind = "controllable"\n')
    loaded = _modules_after(["check", str(props), "-q"], tmp_path)
    assert "verifier.explicit.controllability" in loaded  # (the checks did run)
    assert not {"pysat", "scipy", "networkx"} & _tops(loaded)
    heavy = {m for m in loaded if m.startswith(("verifier.mission", "verifier.checks.mission", "verifier.sat",
                                                 "verifier.formats.policy", "verifier.formats.mission"))}
    assert not heavy, sorted(heavy)
    assert not (NOT_FOR_A_WMOD_CHECK - {"verifier.explicit.controllability"}) & loaded


def test_the_other_readers_load_when_their_format_is_read():
    """The lazy table still reads and writes every format (the sniffers are the readers' own names)."""
    from verifier.formats import cif, faudes, io, sniff, tct, umdes

    assert (tct.looks_like_des, tct.looks_like_ads, faudes.looks_like_faudes, umdes.looks_like_umdes,
            cif.looks_like_cif) == (sniff.looks_like_des, sniff.looks_like_ads, sniff.looks_like_faudes,
                                    sniff.looks_like_umdes, sniff.looks_like_cif)
    assert all(f.reader is not None for f in io.FORMATS.values())
    assert {n for n, f in io.FORMATS.items() if f.writer is None} == {"wdes"}


def test_the_process_asks_openblas_for_one_thread(monkeypatch):
    """``verifier`` sets OPENBLAS_NUM_THREADS=1 before NumPy loads (its spinning worker cost 40-70 ms a run),
    keeps a value the user gave, and changes nothing once NumPy is loaded."""
    from verifier.cli import one_blas_thread

    monkeypatch.delitem(sys.modules, "numpy", raising=False)
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    one_blas_thread()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    one_blas_thread()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "2"
    monkeypatch.setitem(sys.modules, "numpy", object())
    monkeypatch.delenv("OPENBLAS_NUM_THREADS")
    one_blas_thread()
    assert "OPENBLAS_NUM_THREADS" not in os.environ


def test_the_static_engine_kinds_are_the_engines_own():
    """The registry names each engine's kinds without importing it; they must be the engine modules' KINDS."""
    from verifier.checks import engines
    from verifier.explicit import engine as explicit_engine
    from verifier.sat import engine as sat_engine

    assert engines.EXPLICIT_KINDS == explicit_engine.KINDS
    assert engines.SAT_KINDS == sat_engine.KINDS
    assert engines.ENGINES["sat"].kinds == sat_engine.KINDS
