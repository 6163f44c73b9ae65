"""Sparse keys held to the dense arrays they stand for: keys and export work on tracks (a
morph's values on runs of consecutive keys), and must keep exactly the keys, and write exactly the
bytes, that morph x key arrays would. The references here are the dense forms, written out
plainly: keys.changing over a (morphs, keys) array, and a weights accessor built from full
rows of every driven target."""
from __future__ import annotations

import cProfile

import numpy as np
import pytest

from azeec.gltf.avatar import MorphTarget
from azeec.gltf.export import Binding, _output_fields, _weights, driven
from azeec.pipeline.keys import changing
from azeec.pipeline import tracks
from azeec.pipeline.curves import run_members, runs, runs_of
from azeec.pipeline.tracks import Keyframes, Track, changing_keys, kept

F32 = np.float32


def random_rows(rng, morphs: int, count: int, dtype) -> np.ndarray:
    """Rows mostly at rest, with runs of held values, steps and a few -0.0."""
    rows = np.zeros((morphs, count), dtype=dtype)
    for row in rows:
        for _ in range(rng.integers(0, 4)):
            a = int(rng.integers(0, count))
            b = min(count, a + int(rng.integers(1, 12)))
            row[a:b] = rng.choice([rng.uniform(-1.2, 1.2), 1.0, 0.5]) if rng.random() < 0.5 else rng.uniform(-1, 1, b - a)
        row[rng.random(count) < 0.05] = -0.0
    return rows


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("seed", range(120))
def test_tracks_keep_the_keys_dense_rows_keep(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    monkeypatch.setattr(tracks, "CHUNK", int(rng.choice([1, 2, 3, 7, 1 << 16])))    # entries looked at at once
    morphs, count = int(rng.integers(0, 5)), int(rng.integers(1, 60))
    cubic = bool(rng.integers(0, 2))
    times = np.arange(count, dtype=F32)
    if cubic:
        values, ins, outs = (random_rows(rng, morphs, count, np.float64) for _ in range(3))
        ins[rng.random(ins.shape) < 0.7] = 0.0
        outs[rng.random(outs.shape) < 0.7] = 0.0
        keys = Keyframes.from_dense("CUBICSPLINE", tuple(f"M{i}" for i in range(morphs)), times, values, ins, outs)
        keep = changing(values, ins, outs)
    else:
        values = random_rows(rng, morphs, count, np.float32)
        keys = Keyframes.from_dense("LINEAR", tuple(f"M{i}" for i in range(morphs)), times, values)
        keep = changing(values)
    assert sum(len(k.at) for k in keys.tracks) <= values.size        # sparse: no more than dense
    assert np.array_equal(changing_keys(keys.tracks, count, tangents=cubic), keep)
    after = Keyframes(keys.interpolation, keys.morphs, times[keep], kept(keys.tracks, keep))
    assert same_bits(after.values, values[:, keep])
    if cubic:
        assert same_bits(after.in_tangents, ins[:, keep]) and same_bits(after.out_tangents, outs[:, keep])
    else:
        assert not after.in_tangents.any() and after.in_tangents.shape == values[:, keep].shape


@pytest.mark.parametrize("seed", range(60))
def test_a_track_of_runs_gives_back_the_keys_it_was_made_of(seed):
    """A track keeps its keys as runs of consecutive keys; every view of them (all, a slice of
    entries, the entries on a stretch of keys) is what the plain key array says."""
    rng = np.random.default_rng(seed)
    at = np.flatnonzero(rng.random(int(rng.integers(0, 200))) < rng.uniform(0.05, 0.95)) + int(rng.integers(0, 5))
    keys = Track.at_keys(at, np.ones(len(at), dtype=F32))
    assert same_bits(keys.at, at.astype(np.int32))
    lengths = np.diff(keys.offsets)
    assert np.all(lengths > 0) and not np.any(keys.firsts[1:] == keys.firsts[:-1] + lengths[:-1])   # fewest runs
    for _ in range(10):
        lo, hi = sorted(int(x) for x in rng.integers(0, len(at) + 1, 2))
        assert same_bits(keys.keys(lo, hi), at[lo:hi].astype(np.int32))
        first, stop = sorted(int(x) for x in rng.integers(0, (at[-1] if len(at) else 0) + 3, 2))
        assert keys.entries(first, stop) == tuple(int(i) for i in np.searchsorted(at, (first, stop)))


@pytest.mark.parametrize("seed", range(60))
def test_the_union_of_ranges_as_runs_is_the_plain_union(seed):
    """curves.runs, run_members and runs_of against a set of integers built one by one."""
    rng = np.random.default_rng(seed)
    m = int(rng.integers(0, 8))
    lo = np.sort(rng.integers(0, 60, m))
    hi = lo + rng.integers(-2, 12, m)
    union = np.array(sorted({k for a, b in zip(lo, hi) for k in range(a, b)}), dtype=np.int32)
    firsts, offsets = runs(lo, hi)
    assert same_bits(run_members(firsts, offsets), union)
    assert [a.tolist() for a in runs_of(union)] == [firsts.tolist(), offsets.tolist()]
    for _ in range(5):
        a, b = sorted(int(x) for x in rng.integers(0, len(union) + 1, 2))
        assert same_bits(run_members(firsts, offsets, a, b), union[a:b])


class TableCurve:
    """A curve under way on ranges of key indices, its value at a time read from a table."""

    def __init__(self, rng, count: int):
        m = int(rng.integers(0, 6))
        self.lo = np.sort(rng.integers(0, count, m))
        self.hi = np.minimum(self.lo + rng.integers(0, 25, m), count)
        self.table = rng.choice([0.0, -0.0, 0.5, 1.0], count) if rng.random() < 0.5 else rng.uniform(-1, 1, count)
        self.table[rng.random(count) < 0.3] = 0.0

    def support_runs(self, t):
        return runs(self.lo, self.hi)

    def value(self, t):
        return self.table[t.astype(np.int64)]


@pytest.mark.parametrize("seed", range(60))
def test_a_linear_track_made_a_chunk_at_a_time_is_the_track_of_the_whole(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    monkeypatch.setattr(tracks, "CHUNK", int(rng.choice([1, 2, 3, 7, 1 << 16])))
    count = int(rng.integers(1, 80))
    curve, t = TableCurve(rng, count), np.arange(count, dtype=np.float64)
    at = run_members(*curve.support_runs(t))
    whole = tracks.track(at, curve.value(t[at]).astype(F32))
    made = tracks.linear_track(curve, t)
    assert same_bits(made.at, whole.at) and same_bits(made.values, whole.values)
    profiled = cProfile.Profile().runcall(tracks.linear_track, curve, t)    # a profiler holds the frames' arrays
    assert same_bits(profiled.at, whole.at) and same_bits(profiled.values, whole.values)
    assert made.values.base is None and made.values.flags.owndata      # holds only what it keeps


def dense_output(binding: Binding, keys: Keyframes) -> tuple[dict, list[bytes]]:
    """The reference: each driven target's full row summed over its columns in float64,
    stored as float32, keys x parts x targets; sparse over the nonzeros when smaller."""
    width = len(binding.target.names)
    parts = [keys.dense(p) for p in keys.parts]
    full = np.zeros((keys.count, len(parts), width), dtype=F32)
    used = sorted({index for _, index, _ in binding.columns})
    for p, which in enumerate(parts):
        for index in used:
            row = np.zeros(keys.count)
            for j, i, gain in binding.columns:
                if i == index:
                    np.add(row, which[j] if gain == 1.0 else gain * which[j], out=row)
            full[:, p, index] = row
    flat = full.reshape(-1)
    views: list[bytes] = []

    def add_view(data: bytes) -> int:
        views.append(data)
        return len(views) - 1
    nonzero = np.flatnonzero(flat)
    index_dtype = np.uint16 if flat.size <= 0xFFFF else np.uint32
    if len(nonzero) and len(nonzero) * (4 + np.dtype(index_dtype).itemsize) < flat.size * 4:
        fields = dict(count=flat.size, sparse={"count": len(nonzero)})
        add_view(nonzero.astype(index_dtype).tobytes())
        add_view(flat[nonzero].tobytes())
    else:
        fields = dict(count=flat.size)
        add_view(flat.tobytes())
    return fields, views


@pytest.mark.parametrize("seed", range(80))
def test_the_weights_accessor_is_what_dense_rows_give(seed):
    rng = np.random.default_rng(seed)
    morphs, count, width = int(rng.integers(1, 5)), int(rng.integers(1, 40)), int(rng.integers(1, 7))
    cubic = bool(rng.integers(0, 2))
    names = tuple(f"M{i}" for i in range(morphs))
    times = np.arange(count, dtype=F32)
    if cubic:
        values, ins, outs = (random_rows(rng, morphs, count, np.float64) for _ in range(3))
        keys = Keyframes.from_dense("CUBICSPLINE", names, times, values, ins, outs)
    else:
        keys = Keyframes.from_dense("LINEAR", names, times, random_rows(rng, morphs, count, np.float32))
    columns = tuple((int(rng.integers(0, morphs)), int(rng.integers(0, width)),
                     float(rng.choice([1.0, 0.5, -0.7, 1.3]))) for _ in range(rng.integers(1, 6)))
    binding = Binding(MorphTarget(0, 0, tuple(f"t{i}" for i in range(width))), columns)
    views: list[bytes] = []

    def add_view(data) -> int:      # one array, a Deferred piece, or a list of them one after the other
        parts = data if isinstance(data, list) else [data]
        views.append(b"".join(d.tobytes() if isinstance(d, np.ndarray) else b"".join(map(bytes, d)) for d in parts))
        return len(views) - 1
    chunk = int(rng.choice([1, 3, 7, 1 << 16]))         # keys put in order at once
    fields = _output_fields(lambda: _weights(binding, keys, chunk), count * len(keys.parts) * width, add_view,
                            "a weight")
    expected, expected_views = dense_output(binding, keys)
    assert fields["count"] == expected["count"]
    assert ("sparse" in fields) == ("sparse" in expected)
    if "sparse" in fields:
        assert fields["sparse"]["count"] == expected["sparse"]["count"]
    assert views == expected_views
    eager = views[:]
    views.clear()      # made as the file is written (a long animation): the same fields and bytes
    assert _output_fields(lambda: _weights(binding, keys, chunk), count * len(keys.parts) * width, add_view, "a weight",
                          deferred=True) == fields
    assert views == eager
    for index, at, (sums,) in driven(binding, keys):       # what overflow warnings read
        assert np.all(np.diff(at) > 0) and len(at) == len(sums)


def test_tracks_of_lets_a_curve_go_after_its_last_use():
    """A lean compile releases each curve once no later one asks for it: an AU a corrective
    multiplies lives until the corrective's keys are made, and nothing is released without
    release=True."""
    from azeec.pipeline.tracks import tracks_of
    events = []

    class Curve:
        def __init__(self, name, factors=()):
            self.name, self.factors = name, factors

        def release(self):
            events.append(("release", self.name))
    au1, au4, au12 = Curve("AU1"), Curve("AU4"), Curve("AU12")
    corrective = Curve("AU1+AU4", (au1, au4))

    def make(curve):
        events.append(("make", curve.name))
        return curve.name
    assert tracks_of([au1, au4, au12, corrective], make) == ["AU1", "AU4", "AU12", "AU1+AU4"]
    assert all(kind == "make" for kind, _ in events)
    events.clear()
    tracks_of([au1, au4, au12, corrective], make, release=True)
    assert events == [("make", "AU1"), ("make", "AU4"), ("make", "AU12"), ("release", "AU12"),
                      ("make", "AU1+AU4"), ("release", "AU1"), ("release", "AU4"), ("release", "AU1+AU4")]
