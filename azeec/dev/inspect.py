"""Read back a .glb's morph animation and evaluate it as the glTF spec says.

Written apart from export so tests (and `azeec sample`) check the file, not
the compiler's intentions.
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass

import numpy as np
import pygltflib

from azeec.gltf import container

def accessor_array(doc, blob: bytes, index: int, stored: bool = False) -> np.ndarray:
    """Accessor `index` of a pygltflib document, decoded by the container: float64, (count, width);
    `stored`: normalized integers as the file stores them."""
    return container.decode(_plain(doc.accessors[index]), [_plain(v) for v in doc.bufferViews or []], blob,
                            normalize=not stored)


def _plain(obj):
    """A pygltflib object as the JSON it stands for (unset fields left out)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: _plain(v) for f in dataclasses.fields(obj) if (v := getattr(obj, f.name)) is not None}
    return obj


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
    """(a pygltflib document, for its attribute access, and buffer 0) of a .glb azeec wrote,
    split by the container."""
    document = container.read_glb(data)
    return pygltflib.GLTF2.from_json(json.dumps(document.gltf), infer_missing=True), document.blob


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
