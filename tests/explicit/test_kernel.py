"""The compiled kernels (numba) against the numpy path: the same ids, parents, edges and verdicts.

Every test runs the same step or search twice, ``VERIFIER_KERNEL=numpy`` and ``VERIFIER_KERNEL=numba``,
and compares everything a caller can see: state numbering (keys, local rows, parents, parent events,
layers), transition counts, recorded edges in all three forms, monitor hits, predicate hits,
verdicts and counterexample traces.  The searches also switch from numpy to the kernels part-way
(``auto`` with a small ``KERNEL_AFTER``), which is what a large search does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

pytest.importorskip("numba")

from strategies import models  # noqa: E402

from verifier.explicit import explore as explore_mod  # noqa: E402
from verifier.explicit.controllability import check_controllability  # noqa: E402
from verifier.explicit.explore import Monitor, explore  # noqa: E402
from verifier.explicit.nonblocking import check_nonblocking  # noqa: E402
from verifier.explicit.product import SyncProduct  # noqa: E402
from verifier.explicit import kernel as kernel_mod  # noqa: E402
from verifier.explicit import statespace  # noqa: E402
from verifier.explicit.statespace import AdaptiveIndex, DenseIndex, HashIndex, kernels  # noqa: E402
from verifier.model.automaton import Automaton, ComponentKind, Event, EventKind  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
WATERS = ROOT / "models" / "waters"


@pytest.fixture
def kern(monkeypatch):
    monkeypatch.setenv("VERIFIER_KERNEL", "numba")
    mod = kernels()
    assert mod is not None
    return mod


def _mode(monkeypatch, mode, after=None, parallel=False):
    """Select the path; ``parallel``: the parallel kernels on every batch (with numba's threads, if more than one)."""
    monkeypatch.setenv("VERIFIER_KERNEL", mode)
    if after is not None:
        monkeypatch.setattr(explore_mod, "KERNEL_AFTER", after)
    monkeypatch.setattr(explore_mod, "PARALLEL_ROWS", 1 if parallel else 1 << 12)
    monkeypatch.setattr(statespace, "_PARALLEL", 1 if parallel else 1 << 15)
    monkeypatch.setattr(kernel_mod, "_THREADS", [2 if parallel else 1])  # (two blocks even on one core)


# -- the state index -------------------------------------------------------------------------------------------

def _batches(seed, n_batches, hi, words=1):
    rng = np.random.default_rng(seed)
    out = []
    for b in range(n_batches):
        n = int(rng.integers(0, 9)) if b % 4 == 3 else int(rng.integers(0, 2000))  # tiny batches: first occurrences
        out.append(rng.integers(0, hi, (n, words)).astype(np.int64))
    return out


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("kind", ["hash1", "hash2", "dense", "adaptive"])
def test_index_kernel_numbers_as_numpy(kern, monkeypatch, seed, kind):
    make = {
        "hash1": lambda: HashIndex(1, capacity=16),
        "hash2": lambda: HashIndex(2, capacity=16),
        "dense": lambda: DenseIndex(5000),
        "adaptive": lambda: AdaptiveIndex(5000, capacity=16),
    }[kind]
    ref, fast = make(), make()
    fast.kernel = kern
    if seed % 2:  # the parallel look-ups first
        monkeypatch.setattr(statespace, "_PARALLEL", 1)
        monkeypatch.setattr(kernel_mod, "_THREADS", [2])
    words = 2 if kind == "hash2" else 1
    hi = 60 if words == 2 else 4000
    for keys in _batches(seed, 25, hi, words):
        r_ids, r_new = ref.insert(keys)
        f_ids, f_new = fast.insert(keys)
        assert np.array_equal(r_ids, f_ids) and np.array_equal(r_new, f_new)
        assert ref.size == fast.size and np.array_equal(ref.keys, fast.keys)
        assert np.array_equal(fast.lookup(keys), f_ids)
    absent = np.full((1, words), 4999, dtype=np.int64)
    assert fast.lookup(absent)[0] == -1 == ref.lookup(absent)[0]


@given(st.lists(st.lists(st.integers(0, 300), max_size=120), min_size=1, max_size=10), st.booleans())
@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_index_kernel_and_numpy_share_one_table(kern, batches, switch_each):
    """A table filled by one path is read and extended correctly by the other (the search may switch)."""
    ref, mixed = HashIndex(1, capacity=16), HashIndex(1, capacity=16)
    for i, batch in enumerate(batches):
        keys = np.array(batch, dtype=np.int64).reshape(-1, 1)
        mixed.kernel = kern if (i % 2 == 0 or not switch_each) else None
        r = ref.insert(keys)
        m = mixed.insert(keys)
        assert np.array_equal(r[0], m[0]) and np.array_equal(r[1], m[1])
        mixed.kernel = None if mixed.kernel is not None else kern
        assert np.array_equal(mixed.lookup(keys), m[0])


def test_hash_kernel_handles_many_colliding_keys(kern):
    ref, fast = HashIndex(1, capacity=16), HashIndex(1, capacity=16)
    fast.kernel = kern
    keys = (np.arange(20000, dtype=np.int64) << 20).reshape(-1, 1)
    both = np.concatenate([keys, keys[::-1]])
    r, f = ref.insert(both), fast.insert(both)
    assert np.array_equal(r[0], f[0]) and np.array_equal(r[1], f[1]) and fast.size == 20000


# -- searches ---------------------------------------------------------------------------------------------------

def _space_tuple(s, edges):
    out = [s.n_states, s.n_transitions, s.complete, s.stop_reason, list(s.layer_starts), s.keys.tolist(),
           s.local.tolist(), s.parent.tolist(), s.parent_event.tolist(), [v.tolist() for v in s.violations],
           s.bad.tolist()]
    if edges == "reverse":
        out.append(s.reverse_edges.tolist())  # (in the same order too: event by event, rows ascending, per chunk)
    elif edges:
        out.append([None if e is None else e.tolist() for e in s.edges])
    return out


def _both(monkeypatch, sp, **kw):
    _mode(monkeypatch, "numpy")
    a = _space_tuple(explore(sp, **kw), kw.get("record_edges", False))
    _mode(monkeypatch, "numba")
    b = _space_tuple(explore(sp, **kw), kw.get("record_edges", False))
    _mode(monkeypatch, "auto", after=3, parallel=True)  # numpy first, the (parallel) kernels from 3 states on
    c = _space_tuple(explore(sp, **kw), kw.get("record_edges", False))
    _mode(monkeypatch, "auto", after=3)  # numpy first, the one-pass kernel (where it applies) from 3 states on
    d = _space_tuple(explore(sp, **kw), kw.get("record_edges", False))
    assert d == a
    return a, b, c


_INDEXES = {
    "hash": lambda layout: HashIndex(layout.n_words, capacity=16),  # grows (and is re-placed) many times
    "adaptive": lambda layout: AdaptiveIndex(max(layout.space_exact, 1), capacity=16),  # hash, then dense part-way
}


def _counting(monkeypatch, name):
    """Count the calls of ``explore_mod.<name>`` (which path a search took)."""
    calls = [0]
    orig = getattr(explore_mod, name)

    def wrapped(*a, **k):
        calls[0] += 1
        return orig(*a, **k)

    monkeypatch.setattr(explore_mod, name, wrapped)
    return calls


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("index", ["default", "hash", "adaptive"])
@pytest.mark.parametrize("record", [False, "reverse"])
def test_one_pass_kernel_numbers_as_numpy_on_every_index(monkeypatch, seed, index, record):
    """The one-pass kernel (expand_chunk) on the dense, hash and adaptive indexes, tiny and large chunks."""
    comps = _random_components(300 + seed, k=6, n_events=12, max_states=6)
    sp = SyncProduct(comps)
    if index != "default":
        monkeypatch.setattr(explore_mod, "make_index", _INDEXES[index])
    fused = _counting(monkeypatch, "_chunk_fused")
    for chunk in (1, 7, 1 << 18):  # one row a chunk: batches of at most eight successors (first occurrences win)
        a, b, c = _both(monkeypatch, sp, record_edges=record, chunk=chunk)
        assert a == b == c
    assert fused[0] > 0
    if index == "adaptive":
        _mode(monkeypatch, "numba")
        assert explore(sp, chunk=7).index.dense or sp.layout.space_exact < 64


@pytest.mark.parametrize("seed", range(4))
def test_predecessor_lists_by_counting_equal_the_sorted_ones(monkeypatch, seed):
    """After a compiled search ReverseGraph places the edge chunks by counting: the same lists, as sets."""
    from verifier.explicit.explore import ReverseGraph, backward

    comps = _random_components(400 + seed, k=6, n_events=10, max_states=7)
    sp = SyncProduct(comps)
    graphs, spaces = [], []
    for mode in ("numpy", "numba"):
        _mode(monkeypatch, mode)
        s = explore(sp, record_edges="reverse", chunk=7)
        spaces.append(s)
        graphs.append(ReverseGraph(s, consume=True))
    g0, g1 = graphs
    assert spaces[1].kernel is not None and spaces[1].reverse_edges is None  # (handed over)
    assert g0.kernel is None and g1.kernel is not None  # (the compiled backward layers run after a compiled search)
    assert np.array_equal(g0.indptr, g1.indptr)
    for v in range(g0.n_states):
        lo, hi = g0.indptr[v], g0.indptr[v + 1]
        assert sorted(g0.preds[lo:hi].tolist()) == sorted(g1.preds[lo:hi].tolist())
    marked = spaces[0].marked()
    assert np.array_equal(backward(g0, marked), backward(g1, marked))


def _random_components(seed, k, n_events, max_states, p_alpha=0.35, p_def=0.6):
    """``k`` random deterministic automata over ``n_events`` shared events (dense and sparse mixes)."""
    rng = np.random.default_rng(seed)
    evs = [Event(f"e{j}", EventKind.UNCONTROLLABLE if j % 3 == 0 else EventKind.CONTROLLABLE) for j in range(n_events)]
    comps = []
    for c in range(k):
        n = int(rng.integers(1, max_states + 1))
        alpha = [e for e in evs if rng.random() < p_alpha] or [evs[int(rng.integers(n_events))]]
        states = [f"s{i}" for i in range(n)]
        trans = [(states[q], e.name, states[int(rng.integers(n))]) for q in range(n) for e in alpha if rng.random() < p_def]
        marked = [s for s in states if rng.random() < 0.5]
        kind = ComponentKind.PLANT if c % 2 == 0 else ComponentKind.SPEC
        comps.append(Automaton.from_transitions(f"A{c}", kind, alpha, states, states[0], trans, marked=marked))
    return comps


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("record", [False, True, "pairs", "reverse"])
def test_random_products_search_alike(monkeypatch, seed, record):
    comps = _random_components(seed, k=6, n_events=10, max_states=7)
    sp = SyncProduct(comps)
    a, b, c = _both(monkeypatch, sp, record_edges=record, chunk=7)
    assert a == b == c


@pytest.mark.parametrize("seed", range(4))
def test_many_events_and_several_key_words(monkeypatch, seed):
    """More than 64 events (several enabled-set words) and keys of several words."""
    comps = _random_components(100 + seed, k=40, n_events=150, max_states=4, p_alpha=0.03, p_def=0.8)
    sp = SyncProduct(comps)
    assert len(sp.events) > 64
    if seed % 2:
        comps = comps + [Automaton.from_transitions(f"W{i}", ComponentKind.PLANT, [Event(f"w{i}")], ["a", "b", "c"],
                                                    "a", [("a", f"w{i}", "b")], marked=["a"]) for i in range(45)]
        sp = SyncProduct(comps)
        assert sp.layout.n_words > 1
    a, b, c = _both(monkeypatch, sp, record_edges=True, max_states=20_000, chunk=500)
    assert a == b == c


@pytest.mark.parametrize("many", [False, True])
def test_auto_switches_on_transitions_too(monkeypatch, many):
    """``auto`` takes the kernels once the search generated KERNEL_AFTER_TRANSITIONS transitions (or the
    smaller bound on an alphabet of MANY_EVENTS events), whatever its states, and numbers as numpy does."""
    comps = _random_components(7, k=6, n_events=10, max_states=7)
    sp = SyncProduct(comps)
    _mode(monkeypatch, "numpy")
    want = _space_tuple(explore(sp, record_edges="reverse", chunk=7), "reverse")
    loaded = []
    real = explore_mod.kernels
    monkeypatch.setattr(explore_mod, "kernels", lambda: loaded.append(1) or real())
    _mode(monkeypatch, "auto", after=1 << 30)
    monkeypatch.setattr(explore_mod, "MANY_EVENTS", 1 if many else 1 << 20)
    monkeypatch.setattr(explore_mod, "KERNEL_AFTER_TRANSITIONS", 1 << 30 if many else 20)
    monkeypatch.setattr(explore_mod, "KERNEL_AFTER_TRANSITIONS_MANY", 20 if many else 1 << 30)
    assert _space_tuple(explore(sp, record_edges="reverse", chunk=7), "reverse") == want
    assert loaded == [1]
    monkeypatch.setattr(explore_mod, "MANY_EVENTS", 1 << 20)
    monkeypatch.setattr(explore_mod, "KERNEL_AFTER_TRANSITIONS", 1 << 30)
    loaded.clear()
    assert _space_tuple(explore(sp, record_edges="reverse", chunk=7), "reverse") == want
    assert loaded == []  # (below every bound the numpy path alone)


@pytest.mark.parametrize("seed", range(6))
def test_monitors_predicate_and_admit_alike(monkeypatch, seed):
    comps = _random_components(200 + seed, k=5, n_events=8, max_states=6)
    sp = SyncProduct(comps)
    mons = [Monitor(j, tuple(int(p) for p in sp.participants[j][:1]), tuple(int(p) for p in sp.participants[j][1:]))
            for j in range(len(sp.events)) if len(sp.participants[j]) > 1]
    pred = lambda rows: (rows[:, 0] == 1) & (rows[:, -1] == 0)  # noqa: E731
    admit = lambda keys: keys[:, 0] % 5 != 3  # noqa: E731
    for expand in (True, False):
        a, b, c = _both(monkeypatch, sp, monitors=mons, predicate=pred, expand_violating=expand, record_edges=True,
                        chunk=5)
        assert a == b == c
    if sp.layout.encode(sp.initial_local)[0, 0] % 5 != 3:
        a, b, c = _both(monkeypatch, sp, admit=admit, record_edges="reverse", chunk=5)
        assert a == b == c


@given(models())
@settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_random_models_give_the_same_verdicts_and_counterexamples(monkeypatch, m):
    out = []
    for mode in ("numpy", "numba"):
        _mode(monkeypatch, mode)
        nb = check_nonblocking(m.components)
        ct = check_controllability(list(m.plants), list(m.specs))
        out.append([(r.verdict, r.states, r.transitions, r.counterexample) for r in (nb, ct)])
    assert out[0] == out[1]


@pytest.mark.parametrize("name", ["simple/small_factory_2", "simple/cell_block", "simple/ipc_lswitch", "simple/debounce",
                                  "bmw/tuer1", "philo/dining_philosophers_05"])
def test_waters_models_check_alike(monkeypatch, name):
    from verifier.formats.io import read_model

    path = WATERS / f"{name}.wmod"
    if not path.is_file():
        pytest.skip(f"{path} not shipped")
    comps = [a for a in read_model(path).components if a.kind is not ComponentKind.PROPERTY]
    out = []
    for mode, after, par in (("numpy", None, False), ("numba", None, False), ("auto", 50, True)):
        _mode(monkeypatch, mode, after, par)
        r = check_nonblocking(comps)
        out.append((r.verdict, r.states, r.transitions, r.counterexample))
    assert out[0] == out[1] == out[2]


def test_threads_default_to_one_and_are_validated(kern, monkeypatch):
    monkeypatch.setattr(kernel_mod, "_THREADS", [])
    monkeypatch.delenv("VERIFIER_THREADS", raising=False)
    assert kern.threads() == 1
    monkeypatch.setattr(kernel_mod, "_THREADS", [])
    monkeypatch.setenv("VERIFIER_THREADS", "two")
    with pytest.raises(ValueError, match="VERIFIER_THREADS"):
        kern.threads()


def test_kernel_mode_is_validated(monkeypatch):
    monkeypatch.setenv("VERIFIER_KERNEL", "fortran")
    with pytest.raises(ValueError, match="VERIFIER_KERNEL"):
        kernels()
    monkeypatch.setenv("VERIFIER_KERNEL", "numpy")
    assert kernels() is None


def test_a_bad_kernel_setting_is_bad_input_exit_2_never_an_internal_error(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path
    model = Path(__file__).resolve().parents[2] / "models/waters/transfer_line/tline_1.wmod"
    env = {**os.environ, "VERIFIER_KERNEL": "fortran"}
    p = subprocess.run([sys.executable, "-m", "verifier", "nonblocking", str(model)], capture_output=True,
                       text=True, env=env, cwd=tmp_path)
    out = p.stdout + p.stderr  # an error row of the check, exit 2
    assert p.returncode == 2, out
    assert "VERIFIER_KERNEL='fortran'" in out and "internal error" not in out


@pytest.mark.parametrize("index", ["default", "hash"])
def test_one_pass_kernel_stops_at_the_id_limit_as_numpy(monkeypatch, index):
    """Near the id limit the one-pass kernel hands the chunk to the step path, which raises as numpy does."""
    comps = _random_components(7, k=6, n_events=10, max_states=7)
    sp = SyncProduct(comps)
    if index != "default":
        monkeypatch.setattr(explore_mod, "make_index", _INDEXES[index])
    n = explore(sp).n_states
    assert n > 40
    monkeypatch.setattr(statespace, "MAX_STATES", 30)
    for mode in ("numpy", "numba"):
        _mode(monkeypatch, mode)
        with pytest.raises(OverflowError):
            explore(sp, record_edges="reverse", chunk=7)


@pytest.mark.parametrize("words", [1, 2, 3])
def test_enabled_counts_every_bit(words):
    """The per-event counts (the lowest set bit by ``tzcnt``) on every bit position, one word and several."""
    rng = np.random.default_rng(18 + words)
    all_ev = rng.integers(0, 2**63, size=words, dtype=np.int64).view(np.uint64) | np.uint64(1)
    all_ev[-1] |= np.uint64(1) << np.uint64(63)
    nb = 3
    en = np.empty((nb, words), np.uint64)
    counts = np.zeros(64 * words, np.int64)
    m = kernel_mod.enabled_counts(np.zeros((nb, 0), np.uint8), np.arange(nb, dtype=np.int64), np.zeros(0, np.int64),
                                  np.zeros((0, words), np.uint64), all_ev, en, counts)
    bits = np.array([(int(all_ev[j // 64]) >> (j % 64)) & 1 for j in range(64 * words)])
    assert (counts == nb * bits).all()
    assert m == nb * int(bits.sum())
    assert (en == all_ev[None, :]).all()

