"""Keyframes as keys hands them to export: one float32 time axis shared by every morph, and
each morph's keys as a sparse track, (key index, value) pairs where the morph is not at rest.

A long utterance has hundreds of thousands of keys and tens of morphs, each moving over a
small part of the animation: a morph x key array would be mostly zeros, several of them at
once at the peak. Every key missing from a track is +0.0, value and tangents, exactly as a
dense row would hold it, so `row` and the dense views give back the very arrays the keys
stand for (what tests, the trace and small tools read).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PARTS = {"LINEAR": ("values",), "CUBICSPLINE": ("in_tangents", "values", "out_tangents")}   # the file's order
INDEX = np.int32        # a track's key indices: keys stay far below 2^31 (MAX_DURATION at float32 steps)


@dataclass(eq=False, repr=False)
class Track:
    """One morph's keys away from rest: sorted key indices and what the morph has there."""
    at: np.ndarray                          # (n,) INDEX, increasing
    values: np.ndarray                      # (n,) float32 (LINEAR) or float64 (CUBICSPLINE)
    in_tangents: np.ndarray | None = None   # (n,) per second; None for LINEAR
    out_tangents: np.ndarray | None = None

    def part(self, name: str) -> np.ndarray:
        found = getattr(self, name)
        return found if found is not None else np.zeros(len(self.at), dtype=self.values.dtype)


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
    return Track(np.asarray(at)[keep].astype(INDEX), values[keep],
                 *(None if x is None else x[keep] for x in (ins, outs)))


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


CHUNK = 1 << 16     # times a curve is evaluated at in one go: its temporaries stay in cache


def linear_track(curve, t: np.ndarray) -> Track:
    """A curve's LINEAR track on the sorted times t: its float32 values where it is under way
    (support_at), evaluated and kept a chunk at a time (`track` of the whole, without its
    temporaries: at 100,000 applications they were 130 MB for one curve)."""
    at = curve.support_at(t).astype(INDEX)
    pieces = [track(part, curve.value(t[part]).astype(np.float32))
              for part in (at[k:k + CHUNK] for k in range(0, len(at), CHUNK))]
    if len(pieces) == 1:
        return pieces[0]
    return Track(np.concatenate([p.at for p in pieces] or [at]),
                 np.concatenate([p.values for p in pieces] or [np.zeros(0, dtype=np.float32)]))


@dataclass(eq=False, repr=False)
class Keyframes:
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
        at, v = keys.at, keys.values
        if not len(at):
            continue
        joined = at[1:] == at[:-1] + 1            # the next key is on the track too
        after = np.concatenate([np.where(joined, v[:-1] != v[1:], v[:-1] != 0), [v[-1] != 0]])
        step = at[after]                          # from at[k] to at[k] + 1 (rest after the track)
        differs[step[step < count - 1]] = True
        rise = at[np.concatenate([[True], ~joined]) & (v != 0)] - 1     # from rest to the track
        differs[rise[rise >= 0]] = True
        if tangents:
            moving[at[(keys.in_tangents != 0) | (keys.out_tangents != 0)]] = True
    same = ~differs
    flat = same[:-1] & same[1:]
    if tangents:
        flat &= ~(moving[:-2] | moving[1:-1] | moving[2:])
    keep[1:-1] = ~flat
    return keep


def kept(tracks, keep: np.ndarray) -> tuple[Track, ...]:
    """The tracks on the keys `keep` leaves, their indices renumbered. The tracks given are
    used up: each one's arrays are compacted in place to hold its kept keys (a track's
    successor needs no memory of its own, which at 100,000 applications was 48 MB more at
    the peak)."""
    index = np.cumsum(keep, dtype=INDEX) - 1
    out = []
    for keys in tracks:
        mine = keep[keys.at]
        n = int(np.count_nonzero(mine))
        parts = []
        for x in (keys.at, keys.values, keys.in_tangents, keys.out_tangents):
            if x is not None:
                x[:n] = index[x[mine]] if x is keys.at else x[mine]
                x = x[:n]
            parts.append(x)
        out.append(Track(*parts))
    return tuple(out)
