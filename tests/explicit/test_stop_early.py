"""The nonblocking check stopped at the first BFS layer with a deadlock (``stop_early``).

Against the naive reference product on random models: a product with a deadlock (an unmarked
reachable state where no event is enabled) fails with a deadlock at the least depth of the
reference's deadlocks, replayed by the reference checker, with partial counts; a product without
one is decided exactly as without ``stop_early`` (verdict, counts, counterexample).  Both search
paths (numpy and the compiled kernels) give the same answer; the CLI flag; the count the Waters
conflict checker reports when it stops at the deadlock of ``dining_philosophers_07`` (6,380 states).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from verifier.explicit.nonblocking import check_nonblocking
from verifier.model.trace import check_counterexample
from verifier.result import Verdict

import reference as ref
from conftest import ROOT
from strategies import models

SETTINGS = dict(deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _deadlock_depth(components):
    prod = ref.sync_product([ref.from_automaton(a) for a in components])
    dead = [s for s in prod["states"] if s not in prod["marked"] and not any((s, e) in prod["delta"] for e in prod["events"])]
    return min((prod["depth"][s] for s in dead), default=None)


def _kernel(monkeypatch, mode):
    if mode == "numba":
        pytest.importorskip("numba")
    monkeypatch.setenv("VERIFIER_KERNEL", mode)


@settings(max_examples=150, **SETTINGS)
@given(models(), st.sampled_from(["numpy", "numba"]))
def test_stops_at_the_nearest_deadlock_or_decides_as_the_full_check(model, mode):
    with pytest.MonkeyPatch.context() as mp:
        _kernel(mp, mode)
        comps = list(model.components)
        early = check_nonblocking(comps, stop_early=True)
        full = check_nonblocking(comps)
    depth = _deadlock_depth(comps)
    if depth is None:
        assert early.verdict is full.verdict and early.counted
        assert (early.states, early.transitions) == (full.states, full.transitions)
        assert (early.counterexample is None) is (full.counterexample is None)
        if full.counterexample is not None:
            assert early.counterexample.trace == full.counterexample.trace
        return
    assert early.verdict is Verdict.FAIL and full.verdict is Verdict.FAIL
    cex = early.counterexample
    assert cex.kind == "deadlock" and len(cex.trace) == depth
    assert check_counterexample(cex, comps).ok
    assert not early.counted and "blocking_states" not in cex.extra
    assert early.states <= full.states
    assert len(full.counterexample.trace) <= depth  # (the full check's trace is a shortest blocking one)


def test_the_cli_flag_stops_where_waters_stops(tmp_path):
    model = ROOT / "models" / "waters" / "philo" / "dining_philosophers_07.wmod"
    run = subprocess.run([sys.executable, "-m", "verifier", "nonblocking", str(model), "--stop-early", "--json", "-q"],
                         capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 1, run.stderr
    doc = json.loads(run.stdout)
    assert doc["verdict"] == "fail" and doc["counted"] is False and doc["states"] == 6380
    assert doc["counterexample"]["kind"] == "deadlock" and doc["counterexample"]["length"] == 7
    assert doc["counterexample"]["replayed"] is True
    full = subprocess.run([sys.executable, "-m", "verifier", "nonblocking", str(model), "--json", "-q"],
                          capture_output=True, text=True, cwd=tmp_path)
    doc = json.loads(full.stdout)
    assert doc["states"] == 41093 and doc["counted"] is True and doc["counterexample"]["length"] == 7
