"""Keyframes as keys hands them to export: one float32 time axis shared by every morph, and
each morph's keys as a sparse track: its values where the morph is not at rest, on runs of
consecutive keys.

A long utterance has hundreds of thousands of keys and tens of morphs, each moving over a
small part of the animation: a morph x key array would be mostly zeros, several of them at
once at the peak. Every key missing from a track is +0.0, value and tangents, exactly as a
dense row would hold it, so `row` and the dense views give back the very arrays the keys
stand for (what tests, the trace and small tools read).
"""
from __future__ import annotations

import functools

import numpy as np

from azeec.base.records import record
from azeec.pipeline.curves import run_members, runs_of

PARTS = {"LINEAR": ("values",), "CUBICSPLINE": ("in_tangents", "values", "out_tangents")}   # the file's order
INDEX = np.int32        # a track's key indices: keys stay far below 2^31 (MAX_DURATION at float32 steps)


@record(eq=False, repr=False)
class Track:
    """One morph's keys away from rest, as runs of consecutive keys: run r holds the keys
    from firsts[r] on, one per entry from offsets[r] to offsets[r + 1]; the parts hold a
    value per entry. A morph moves over stretches thousands of keys long, so an entry's key
    is implied by its run: at 100,000 applications a key index per entry was 114 MB, for
    450,000 runs."""
    firsts: np.ndarray                      # (runs,) INDEX: each run's first key, increasing; fixed once made
    offsets: np.ndarray                     # (runs + 1,) int64: where each run's entries start, then len
    values: np.ndarray                      # (n,) float32 (LINEAR) or float64 (CUBICSPLINE)
    in_tangents: np.ndarray | None = None   # (n,) per second; None for LINEAR
    out_tangents: np.ndarray | None = None

    @classmethod
    def at_keys(cls, at: np.ndarray, values: np.ndarray, ins: np.ndarray | None = None,
                outs: np.ndarray | None = None) -> Track:
        """The track whose entries are at the increasing keys `at`."""
        return cls(*runs_of(at), values, ins, outs)

    def __len__(self) -> int:
        return len(self.values)

    def keys(self, lo: int = 0, hi: int | None = None) -> np.ndarray:
        """The key of each entry from lo to hi (INDEX, increasing), made from the runs."""
        return run_members(self.firsts, self.offsets, lo, len(self) if hi is None else hi)

    @property
    def at(self) -> np.ndarray:
        """Every entry's key, increasing (made on each call: small animations, tests, tools)."""
        return self.keys()

    def entries(self, first: int, stop: int) -> tuple[int, int]:
        """The entries on the keys from first to stop (exclusive), as the positions lo, hi."""
        return self._entry(first), self._entry(stop)

    def _entry(self, key: int) -> int:
        """The position of the first entry on a key >= key."""
        ends = self.ends
        run = int(np.searchsorted(ends, key, "right"))      # the first run that ends after key
        if run == len(ends):
            return len(self)
        return int(self.offsets[run]) + max(0, key - int(self.firsts[run]))

    @functools.cached_property
    def ends(self) -> np.ndarray:
        """One past each run's last key."""
        return self.firsts + (self.offsets[1:] - self.offsets[:-1])

    def part(self, name: str) -> np.ndarray:
        found = getattr(self, name)
        return found if found is not None else np.zeros(len(self), dtype=self.values.dtype)


def _first(x: np.ndarray, n: int) -> np.ndarray:
    """x's first n entries: a view, unless that would hold more than twice what they need
    (then a copy, at most half of x beside it)."""
    return x[:n] if 2 * n >= len(x) else x[:n].copy()


def _runs(firsts: np.ndarray, offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same entries as the fewest runs: empty runs left out, and a run that carries on
    where the one before it ends joined to it."""
    if len(firsts) == 1 and offsets[1] > 0:
        return firsts.astype(INDEX, copy=False), offsets.astype(np.int64, copy=False)
    lengths = offsets[1:] - offsets[:-1]
    joined = firsts[1:] == firsts[:-1] + lengths[:-1]
    if lengths.all() and not joined.any():
        return firsts.astype(INDEX, copy=False), offsets.astype(np.int64, copy=False)
    full = lengths > 0
    firsts, starts, lengths = firsts[full], offsets[:-1][full], lengths[full]
    joined = firsts[1:] == firsts[:-1] + lengths[:-1]
    new = np.concatenate(([True], ~joined)) if len(firsts) else full[:0]
    return firsts[new].astype(INDEX), np.append(starts[new], offsets[-1]).astype(np.int64)


def at_rest(values):
    """Where values are +0.0, what every key missing from a track stands for (a -0.0 is not:
    a dense row would keep it)."""
    return (values == 0) & ~np.signbit(values)


def track(at: np.ndarray, values: np.ndarray, ins: np.ndarray | None = None,
          outs: np.ndarray | None = None) -> Track:
    """A track of the keys at `at`, without those where every part is at rest (+0.0)."""
    rest = at_rest(values)
    for tangent in (ins, outs):
        if tangent is not None:
            rest &= at_rest(tangent)
    keep = np.flatnonzero(~rest)
    return Track.at_keys(np.asarray(at)[keep], values[keep], *(None if x is None else x[keep] for x in (ins, outs)))


def tracks_of(curves, make, release: bool = False) -> list[Track]:
    """make(curve) for each curve, in order. release=True (a lean compile): each curve lets go
    of its indexes (curves.release) once no later curve asks for it (a corrective asks for its
    AUs), so the tracks grow as the curves' indexes go: at 100,000 applications these were
    ~100 MB at the peak."""
    curves = list(curves)
    if not release:
        return [make(curve) for curve in curves]
    last: dict[int, tuple] = {}        # each curve: the last position that asks for it
    for i, curve in enumerate(curves):
        for c in (curve, *getattr(curve, "factors", ())):
            last[id(c)] = (i, c)
    done: dict[int, list] = {}
    for i, c in last.values():
        done.setdefault(i, []).append(c)
    out = []
    for i, curve in enumerate(curves):
        out.append(make(curve))
        for c in done.get(i, ()):
            c.release()
    return out


CHUNK = 1 << 16     # times a curve is evaluated at, or entries looked at, in one go: work arrays stay in cache


def linear_track(curve, t: np.ndarray) -> Track:
    """A curve's LINEAR track on the sorted times t: its float32 values where it is under way
    (support_runs), evaluated and kept a chunk at a time into one array (`track` of the whole,
    without its temporaries: at 100,000 applications they were 130 MB for one curve)."""
    support, entries = curve.support_runs(t)
    count = int(entries[-1])
    if count <= CHUNK:          # in one go
        at = run_members(support, entries)
        value = curve.value(t[at]).astype(np.float32)
        moving = ~at_rest(value)
        return Track.at_keys(at[moving], value[moving])
    values = np.empty(count, dtype=np.float32)
    firsts, offsets, n = [], [], 0
    for k in range(0, count, CHUNK):
        part = run_members(support, entries, k, min(k + CHUNK, count))
        value = curve.value(t[part]).astype(np.float32)
        moving = ~at_rest(value)
        piece, starts = runs_of(part[moving])
        m = int(starts[-1])
        values[n:n + m] = value[moving]
        firsts.append(piece)
        offsets.append(starts[:-1] + n)
        n += m
    firsts, offsets = _runs(np.concatenate(firsts or [np.zeros(0, dtype=INDEX)]),
                            np.concatenate([*offsets, [n]]))
    # the entries at rest given back in place (a view would hold them all, a copy is one more
    # track at the peak); no view of values was ever made, whatever holds a reference to it
    # (a profiler, a debugger), so no reference check
    values.resize(n, refcheck=False)
    return Track(firsts, offsets, values)


@record(eq=False, repr=False)
class Keyframes:
    """What keys hand export: the key times every morph shares and each morph's track."""
    interpolation: str            # "CUBICSPLINE" | "LINEAR"
    morphs: tuple[str, ...]
    times: np.ndarray             # (K,) float32 seconds
    tracks: tuple[Track, ...]     # one per morph

    @property
    def count(self) -> int:
        return len(self.times)

    @property
    def parts(self) -> tuple[str, ...]:
        """The arrays of a key in the file's order: the value, or in-tangent, value, out-tangent."""
        return PARTS[self.interpolation]

    @property
    def dtype(self) -> type:
        """What a track holds: float32 LINEAR values as written, float64 CUBICSPLINE parts."""
        return np.float32 if self.interpolation == "LINEAR" else np.float64

    def row(self, j: int, part: str = "values") -> np.ndarray:
        """Morph j's `part` at every key, dense."""
        keys = self.tracks[j]
        out = np.zeros(self.count, dtype=self.dtype)
        if part in self.parts:
            out[keys.at] = keys.part(part)
        return out

    def dense(self, part: str = "values") -> np.ndarray:
        """(morphs, keys): small animations only (tests, tools); the pipeline reads tracks."""
        return np.stack([self.row(j, part) for j in range(len(self.morphs))]) if self.morphs else \
            np.zeros((0, self.count), dtype=self.dtype)

    @property
    def values(self) -> np.ndarray:
        return self.dense("values")

    @property
    def in_tangents(self) -> np.ndarray:
        return self.dense("in_tangents")

    @property
    def out_tangents(self) -> np.ndarray:
        return self.dense("out_tangents")

    @classmethod
    def from_dense(cls, interpolation: str, morphs: tuple[str, ...], times: np.ndarray, values: np.ndarray,
                   ins: np.ndarray | None = None, outs: np.ndarray | None = None) -> Keyframes:
        """Keyframes from (morphs, keys) arrays (tangents only for CUBICSPLINE)."""
        at = np.arange(values.shape[1])
        cubic = interpolation == "CUBICSPLINE"
        return cls(interpolation, tuple(morphs), times,
                   tuple(track(at, values[j], ins[j] if cubic else None, outs[j] if cubic else None)
                         for j in range(len(morphs))))


def changing_keys(tracks: tuple[Track, ...] | list[Track], count: int, tangents: bool = False) -> np.ndarray:
    """keys.changing on tracks: keep a key unless every morph is constant from the key before
    to the key after (with tangents, none has a nonzero tangent at those three). Only the
    keys on a track and beside one are looked at."""
    keep = np.ones(count, dtype=bool)
    if count <= 2:
        return keep
    differs = np.zeros(count - 1, dtype=bool)     # some morph's key i + 1 differs from its key i
    moving = np.zeros(count, dtype=bool)
    for keys in tracks:
        n = len(keys)
        for lo in range(0, n, CHUNK):       # a chunk of entries and the one after it
            hi, beyond = min(lo + CHUNK, n), min(lo + CHUNK + 1, n)
            at, v = keys.keys(lo, beyond), keys.values[lo:beyond]
            joined = at[1:] == at[:-1] + 1            # the next key is on the track too
            after = np.where(joined, v[:-1] != v[1:], v[:-1] != 0)
            if hi == n:
                after = np.append(after, v[-1] != 0)
            step = at[:hi - lo][after]                # from at[k] to at[k] + 1 (rest after the track)
            differs[step[step < count - 1]] = True
            if tangents:
                mine = slice(lo, hi)
                moving[at[:hi - lo][(keys.in_tangents[mine] != 0) | (keys.out_tangents[mine] != 0)]] = True
        rise = keys.firsts[keys.values[keys.offsets[:-1]] != 0] - 1      # from rest to the track
        differs[rise[rise >= 0]] = True
    same = ~differs
    flat = same[:-1] & same[1:]
    if tangents:
        flat &= ~(moving[:-2] | moving[1:-1] | moving[2:])
    keep[1:-1] = ~flat
    return keep


def kept(tracks, keep: np.ndarray) -> tuple[Track, ...]:
    """The tracks on the keys `keep` leaves, their keys renumbered. The tracks given are used
    up: each one's parts are compacted in place, a chunk of entries at a time, to hold its
    kept keys (a track's successor needs no memory of its own, which at 100,000 applications
    was 48 MB more at the peak)."""
    before = np.zeros(len(keep) + 1, dtype=INDEX)                   # kept keys before each key
    np.cumsum(keep, dtype=INDEX, out=before[1:])
    out = []
    for keys in tracks:
        parts = (keys.values, keys.in_tangents, keys.out_tangents)
        n = 0
        for lo in range(0, len(keys), CHUNK):
            hi = min(lo + CHUNK, len(keys))
            mine = keep[keys.keys(lo, hi)]
            m = int(np.count_nonzero(mine))
            for x in parts:
                if x is not None:
                    x[n:n + m] = x[lo:hi][mine]
            n += m
        starts = before[keys.firsts]
        offsets = np.zeros(len(starts) + 1, dtype=np.int64)
        np.cumsum(before[keys.ends] - starts, out=offsets[1:])
        out.append(Track(*_runs(starts, offsets), *(None if x is None else _first(x, n) for x in parts)))
    return tuple(out)
