"""Read back a .glb's morph animation and evaluate it as the glTF spec says.

Written apart from export so tests (and `azeec sample`) check the file, not
the compiler's intentions.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
NORMALIZE = {np.int8: 127.0, np.uint8: 255.0, np.int16: 32767.0, np.uint16: 65535.0}


def accessor_array(doc, blob: bytes, index: int) -> np.ndarray:
    """Decode an accessor, dense or sparse, to float64 of shape (count, width)."""
    acc = doc.accessors[index]
    dtype = COMPONENTS[acc.componentType]
    width = WIDTH[acc.type]
    if acc.bufferView is not None:
        view = doc.bufferViews[acc.bufferView]
        start = (view.byteOffset or 0) + (acc.byteOffset or 0)
        item = np.dtype(dtype).itemsize * width
        stride = view.byteStride or item
        raw = np.frombuffer(blob, dtype=np.uint8, count=stride * (acc.count - 1) + item if acc.count else 0,
                            offset=start)
        rows = np.lib.stride_tricks.as_strided(raw, shape=(acc.count, item), strides=(stride, 1)) if acc.count else raw
        out = np.frombuffer(np.ascontiguousarray(rows).tobytes(), dtype=dtype).reshape(acc.count, width).astype(float)
    else:
        out = np.zeros((acc.count, width))
    if acc.sparse is not None:
        s = acc.sparse
        iv = doc.bufferViews[s.indices.bufferView]
        idx = np.frombuffer(blob, dtype=COMPONENTS[s.indices.componentType], count=s.count,
                            offset=(iv.byteOffset or 0) + (s.indices.byteOffset or 0))
        vv = doc.bufferViews[s.values.bufferView]
        vals = np.frombuffer(blob, dtype=dtype, count=s.count * width,
                             offset=(vv.byteOffset or 0) + (s.values.byteOffset or 0)).reshape(s.count, width)
        out[idx.astype(np.int64)] = vals
    if acc.normalized and dtype in NORMALIZE:
        out = np.maximum(out / NORMALIZE[dtype], -1.0)
    return out


@dataclass
class WeightTrack:
    node: int
    names: list[str]
    interpolation: str
    times: np.ndarray
    output: np.ndarray   # (K, N) values, or (K, 3, N) for CUBICSPLINE

    def at(self, t: float) -> np.ndarray:
        times, k = self.times, len(self.times)
        cubic = self.interpolation == "CUBICSPLINE"
        values = self.output[:, 1, :] if cubic else self.output
        if t <= times[0]:
            return values[0].copy()
        if t >= times[-1]:
            return values[-1].copy()
        i = int(np.searchsorted(times, t, side="right") - 1)
        i = min(i, k - 2)
        t0, t1 = times[i], times[i + 1]
        h = t1 - t0
        s = (t - t0) / h
        if self.interpolation == "STEP":
            return values[i].copy()
        if not cubic:
            return (1 - s) * values[i] + s * values[i + 1]
        v0, b0 = self.output[i, 1], self.output[i, 2]
        v1, a1 = self.output[i + 1, 1], self.output[i + 1, 0]
        s2, s3 = s * s, s * s * s
        return (2 * s3 - 3 * s2 + 1) * v0 + h * (s3 - 2 * s2 + s) * b0 + (-2 * s3 + 3 * s2) * v1 + h * (s3 - s2) * a1

    def weights(self, t: float) -> dict[str, float]:
        return dict(zip(self.names, map(float, self.at(t))))


def read_glb(data: bytes):
    import pygltflib
    doc = pygltflib.GLTF2.load_from_bytes(data)
    return doc, doc.binary_blob() or b""


def weight_tracks(doc, blob: bytes, animation: int = 0) -> list[WeightTrack]:
    if not doc.animations:
        return []
    anim = doc.animations[animation]
    tracks = []
    for channel in anim.channels:
        if channel.target.path != "weights":
            continue
        sampler = anim.samplers[channel.sampler]
        node = doc.nodes[channel.target.node]
        mesh = doc.meshes[node.mesh]
        count = len(mesh.primitives[0].targets)
        names = (mesh.extras or {}).get("targetNames") or [f"target_{i}" for i in range(count)]
        times = accessor_array(doc, blob, sampler.input)[:, 0]
        out = accessor_array(doc, blob, sampler.output)[:, 0]
        shape = (len(times), 3, count) if sampler.interpolation == "CUBICSPLINE" else (len(times), count)
        tracks.append(WeightTrack(channel.target.node, list(names), sampler.interpolation or "LINEAR", times,
                                  out.reshape(shape)))
    return tracks
