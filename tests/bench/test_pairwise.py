"""``bench/pairwise.py``: model names and module files resolve, and a run of two checkouts prints one row
with equal documents (exit 0)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _pairwise():
    spec = importlib.util.spec_from_file_location("pairwise", ROOT / "bench" / "pairwise.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_names_and_module_files_resolve(tmp_path):
    pw = _pairwise()
    (label, args), = pw.resolve("small_factory_2")
    assert label == "small_factory_2" and args == [str(ROOT / "models/waters/simple/small_factory_2.wmod")]
    f = tmp_path / "plants.wmod"
    f.write_bytes((ROOT / "models/waters/simple/small_factory_2.wmod").read_bytes())
    (label, args), = pw.resolve(str(f))
    assert label == "plants" and args == [str(f.resolve())]
    assert [a for _, a in pw.resolve("auv-plant")] == [[str(pw.AUV), "-c", pw.AUV_PLANTS]]


def test_a_run_of_one_model_prints_one_row():
    r = subprocess.run([sys.executable, str(ROOT / "bench" / "pairwise.py"), "--a", str(ROOT), "--b", str(ROOT),
                        "--runs", "1", "simple/small_factory_2"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    rows = [line for line in r.stdout.splitlines() if line.startswith("| simple/small_factory_2 |")]
    assert len(rows) == 1 and "| 12 |" in rows[0] and "user" in r.stdout.splitlines()[0]
