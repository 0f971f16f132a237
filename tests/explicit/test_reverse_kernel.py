"""The compiled backward kernels (numba) against the numpy path: the same predecessor lists, the same
coreachable states, the same verdicts and counterexamples.

Each test builds the predecessor lists and runs the backward search twice, ``VERIFIER_KERNEL=numpy``
and ``VERIFIER_KERNEL=numba``, on random graphs (hypothesis), with and without ``allowed``, and on
random automata through :func:`check_nonblocking`.  ``auto`` picks the compiled path by edge count
(:data:`verifier.explicit.explore.REVERSE_KERNEL_AFTER`) or when numba is already imported.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

pytest.importorskip("numba")

from strategies import models  # noqa: E402

from verifier.explicit import explore as explore_mod  # noqa: E402
from verifier.explicit import reverse_kernel  # noqa: E402
from verifier.explicit.explore import ReverseGraph, backward, explore, reverse_kernels  # noqa: E402
from verifier.explicit.nonblocking import check_nonblocking  # noqa: E402
from verifier.explicit.product import SyncProduct  # noqa: E402


class _Space:
    """What :class:`ReverseGraph` reads of a search: the state count and the packed reverse edges."""

    def __init__(self, n, src, dst):
        self.n_states = n
        self.reverse_edges = (dst.astype(np.int64) << 32) | src.astype(np.int64)
        self.edges = None


def _graph(monkeypatch, mode, n, src, dst):
    monkeypatch.setenv("VERIFIER_KERNEL", mode)
    return ReverseGraph(_Space(n, src, dst), consume=True)


def _backward_layers(graph, targets, allowed):
    layers = []
    co = backward(graph, targets, allowed=allowed, progress=lambda p: layers.append((p.states, p.depth, p.frontier)))
    return co, layers


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(1, 60), st.integers(0, 400), st.integers(0, 2**32 - 1), st.booleans())
def test_reverse_graph_and_backward_as_numpy(n, m, seed, with_allowed):
    rng = np.random.default_rng(seed)
    src = rng.integers(0, n, m).astype(np.int32)
    dst = rng.integers(0, n, m).astype(np.int32)
    if m and seed % 3 == 0:  # a hub: one long list (numpy's sort inside the kernel)
        dst[: m // 2] = 0
    targets = rng.random(n) < 0.2
    allowed = rng.random(n) < 0.8 if with_allowed else None
    with pytest.MonkeyPatch.context() as mp:
        ref = _graph(mp, "numpy", n, src, dst)
        fast = _graph(mp, "numba", n, src, dst)
    assert ref.kernel is None and fast.kernel is reverse_kernel
    assert np.array_equal(ref.indptr, fast.indptr) and fast.indptr.dtype == ref.indptr.dtype
    assert np.array_equal(ref.preds, fast.preds) and fast.preds.dtype == ref.preds.dtype
    co_ref, layers_ref = _backward_layers(ref, targets, allowed)
    co_fast, layers_fast = _backward_layers(fast, targets, allowed)
    assert np.array_equal(co_ref, co_fast)
    assert layers_ref == layers_fast  # the same layers: counts, depths, frontier sizes
    # independent: a state is coreachable iff a fixpoint over the edge list says so
    co = targets & (allowed if allowed is not None else True)
    while True:
        new = co.copy()
        hit = co[dst] & (allowed[src] if allowed is not None else True)
        new[src[hit]] = True
        if np.array_equal(new, co):
            break
        co = new
    assert np.array_equal(co_fast, co)


def test_auto_takes_the_kernels_by_size(monkeypatch):
    monkeypatch.setenv("VERIFIER_KERNEL", "auto")
    monkeypatch.setattr(explore_mod, "REVERSE_KERNEL_AFTER", 10)
    assert reverse_kernels(10) is reverse_kernel
    monkeypatch.setenv("VERIFIER_KERNEL", "numpy")
    assert reverse_kernels(1 << 40) is None


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(models())
def test_nonblocking_verdict_and_counterexample_as_numpy(model):
    comps = model.components
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("VERIFIER_KERNEL", "numpy")
        ref = check_nonblocking(comps)
        mp.setenv("VERIFIER_KERNEL", "numba")
        fast = check_nonblocking(comps)
    assert (ref.verdict, ref.states, ref.transitions) == (fast.verdict, fast.states, fast.transitions)
    assert ref.details.get("blocking_states") == fast.details.get("blocking_states")
    if ref.counterexample is not None:
        assert ref.counterexample.trace == fast.counterexample.trace


def test_restricted_to_events_as_numpy(monkeypatch):
    """``ReverseGraph(space, events)`` (the synthesis' uncontrollable-only graph) builds the same lists."""
    from small_models import model

    sp = SyncProduct(model().components)
    monkeypatch.setenv("VERIFIER_KERNEL", "numpy")
    space = explore(sp, record_edges=True)
    evs = [j for j, e in enumerate(sp.events) if not e.controllable]
    ref = ReverseGraph(space, evs)
    monkeypatch.setenv("VERIFIER_KERNEL", "numba")
    fast = ReverseGraph(space, evs)
    assert fast.kernel is reverse_kernel
    assert np.array_equal(ref.indptr, fast.indptr) and np.array_equal(ref.preds, fast.preds)


@pytest.mark.parametrize("name", ["philo/dining_philosophers_06", "simple/cell_block", "bmw/vtueren"])
def test_waters_models_as_numpy(name, monkeypatch):
    from pathlib import Path

    from verifier.formats.io import load_model

    comps = load_model(Path(__file__).resolve().parents[2] / "models" / "waters" / f"{name}.wmod").components
    monkeypatch.setenv("VERIFIER_KERNEL", "numpy")
    ref = check_nonblocking(comps)
    monkeypatch.setenv("VERIFIER_KERNEL", "numba")
    fast = check_nonblocking(comps)
    assert (ref.verdict, ref.states, ref.transitions) == (fast.verdict, fast.states, fast.transitions)
    assert ref.details.get("blocking_states") == fast.details.get("blocking_states")
    assert (ref.counterexample is None) == (fast.counterexample is None)
    if ref.counterexample is not None:
        assert ref.counterexample.trace == fast.counterexample.trace
