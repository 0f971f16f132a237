"""State encodings and indexes against plain Python sets and dicts."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from verifier.explicit.statespace import AdaptiveIndex, DenseIndex, Growable, HashIndex, Layout, make_index


@given(st.lists(st.integers(1, 300), min_size=1, max_size=40), st.integers(0, 2**32))
@settings(max_examples=60, deadline=None)
def test_layout_round_trip(sizes, seed):
    lay = Layout(sizes)
    rng = np.random.default_rng(seed)
    local = np.stack([rng.integers(0, s, 50) for s in sizes], axis=1)
    keys = lay.encode(local)
    assert keys.shape == (50, lay.n_words)
    assert np.array_equal(lay.decode(keys), local)
    # distinct rows give distinct keys
    rows = {tuple(r) for r in local.tolist()}
    assert len({tuple(k) for k in keys.tolist()}) == len(rows)


def test_wide_layouts_use_several_words():
    lay = Layout([3] * 70)  # 70 ternary components: about 111 bits
    assert lay.n_words == 2 and lay.space_exact is None


def _reference_insert(seen: dict, batch):
    ids, new = [], []
    for k in batch:
        if k in seen:
            ids.append(seen[k])
            new.append(False)
        else:
            seen[k] = len(seen)
            ids.append(seen[k])
            new.append(True)
    return ids, new


@given(
    st.lists(st.lists(st.tuples(st.integers(0, 40), st.integers(0, 3)), max_size=200), min_size=1, max_size=8),
    st.booleans(),
)
@settings(max_examples=80, deadline=None)
def test_indexes_agree_with_a_dict(batches, dense):
    if dense:
        idx = DenseIndex(41 * 4)
        enc = lambda b: np.array([[x * 4 + y] for x, y in b], dtype=np.int64).reshape(-1, 1)  # noqa: E731
    else:
        idx = HashIndex(2, capacity=16)  # tiny table: forces growth and collisions
        enc = lambda b: np.array(b, dtype=np.int64).reshape(-1, 2)  # noqa: E731
    seen: dict = {}
    for batch in batches:
        keys = enc(batch)
        ids, new = idx.insert(keys)
        # the set of new keys and the id mapping agree with a dict (ids may be numbered
        # in a different order inside a batch, so compare through the keys)
        _reference_insert(seen, [tuple(k) for k in keys.tolist()])
        assert idx.size == len(seen)
        assert int(new.sum()) == len({tuple(k) for k, n in zip(keys.tolist(), new) if n})
        stored = idx.keys
        for k, i in zip(keys.tolist(), ids.tolist()):
            assert stored[i].tolist() == list(k)
        assert np.array_equal(idx.lookup(keys), ids)
    # absent keys are not found
    absent = np.array([[10**9, 7]] if not dense else [[41 * 4 - 1]], dtype=np.int64)
    if tuple(absent[0]) not in seen:
        assert idx.lookup(absent)[0] == -1


def test_hash_index_handles_many_colliding_keys():
    idx = HashIndex(1, capacity=16)
    keys = (np.arange(20000, dtype=np.int64) << 20).reshape(-1, 1)
    ids, new = idx.insert(np.concatenate([keys, keys]))
    assert new.sum() == 20000 and idx.size == 20000
    assert np.array_equal(ids[:20000], ids[20000:])
    assert np.array_equal(idx.lookup(keys), ids[:20000])


def test_make_index_chooses_dense_for_small_spaces():
    assert isinstance(make_index(Layout([4, 4, 4])), DenseIndex)
    assert isinstance(make_index(Layout([3] * 70)), HashIndex)


@given(st.lists(st.lists(st.integers(0, 300), max_size=120), min_size=1, max_size=10))
@settings(max_examples=120, deadline=None)
def test_one_word_hash_index_numbers_as_the_dense_index(batches):
    """The one-word hash path (tiny table: growth, collisions) gives the dense index's ids and new flags exactly.

    The search numbers states by the index's order, so equal numbering keeps state ids, parents and
    counterexamples independent of which index (or which grouping) a product gets.
    """
    dense, hashed = DenseIndex(301), HashIndex(1, capacity=16)
    seen: dict = {}
    for batch in batches:
        keys = np.array(batch, dtype=np.int64).reshape(-1, 1)
        d_ids, d_new = dense.insert(keys)
        h_ids, h_new = hashed.insert(keys)
        assert np.array_equal(d_ids, h_ids) and np.array_equal(d_new, h_new)
        _reference_insert(seen, batch)
        assert hashed.size == dense.size == len(seen)
        assert sorted(hashed.keys[:, 0].tolist()) == sorted(seen)
        assert np.array_equal(hashed.lookup(keys), h_ids) and np.array_equal(dense.lookup(keys), d_ids)
    assert hashed.lookup(np.array([[10**12]], dtype=np.int64))[0] == -1


@pytest.mark.parametrize("seed", range(6))
def test_adaptive_index_switches_to_dense_without_changing_an_id(seed):
    rng = np.random.default_rng(seed)
    space = 40_000
    dense, adaptive = DenseIndex(space), AdaptiveIndex(space, capacity=16)
    switched_at = None
    for b in range(30):
        n = int(rng.integers(0, 3000)) if b % 5 else int(rng.integers(0, 9))  # some tiny batches (scalar path)
        keys = rng.integers(0, space, n).astype(np.int64).reshape(-1, 1)
        d_ids, d_new = dense.insert(keys)
        a_ids, a_new = adaptive.insert(keys)
        assert np.array_equal(d_ids, a_ids) and np.array_equal(d_new, a_new)
        assert np.array_equal(adaptive.keys, dense.keys)
        if adaptive.dense and switched_at is None:
            switched_at = adaptive.size
        assert np.array_equal(adaptive.lookup(keys), a_ids)
    assert switched_at is not None and 0 < switched_at < space  # (it switched, part-way)
    assert adaptive.nbytes <= 4 * space + dense.keys.nbytes * 4


def test_make_index_keeps_large_sparse_spaces_off_the_dense_map():
    assert isinstance(make_index(Layout([1 << 13, 1 << 12])), AdaptiveIndex)  # 2^25 slots
    assert isinstance(make_index(Layout([1 << 12, 1 << 12])), DenseIndex)  # 2^24 slots: at once


def test_growable_grows_and_counts_stored_rows():
    g = Growable((2,), np.int32, capacity=16)
    for i in range(10):
        g.append(np.full((7, 2), i, np.int32))
    assert len(g) == 70 and (g.view()[::7, 0] == np.arange(10)).all()
    assert g.nbytes == 70 * 2 * 4
    buf = g.reserve(100)
    assert buf.shape[0] >= 170
    g.commit(0)
    assert (g.trim() == g.view()).all() and g.nbytes == 70 * 8
