"""Every example in examples/, compiled with the default options, played by three real
consumers: three.js and Babylon.js in headless Chromium, and Blender's glTF importer (bpy).
Each one's morph weights must match the scheduler's curves within 1e-3 at 200 to 240 times
per example (some halfway points coincide), on every target of every animated mesh.

The expected weights come from the scheduler (timeline curves, mapped onto the avatar's
targets through the profile, gains included), not from the file: what is compared is what
the user sees against what azeec meant. Each consumer runs once for all the examples.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

import bpybridge
import jsbridge
from azeec.compiler import compile_source
from consumers import BABYLON, BLENDER, THREE, record
from conftest import ROOT

EXAMPLES = sorted((ROOT / "examples").glob("*.azee"))
UNIFORM, MIDDLES = 200, 40      # times per example: evenly spread, and halfway between keys
AGREE = 1e-3


@dataclass
class Example:
    name: str
    glb: Path
    times: list[float]
    expected: dict[str, dict[str, np.ndarray]]     # node name -> target name -> weight per time


def expected_weights(result, times: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
    """The scheduler's weight of every target of every driven node at `times`."""
    from azeec.gltf.avatar import load_avatar
    from azeec.gltf.export import bind

    avatar = load_avatar(None)
    bindings, _ = bind(avatar, result.keyframes)
    curves = result.timeline.curves
    out: dict[str, dict[str, np.ndarray]] = {}
    for binding in bindings:
        node = avatar.gltf["nodes"][binding.target.node].get("name") or f"node{binding.target.node}"
        targets = {name: np.zeros(len(times)) for name in binding.target.names}
        for row, index, gain in binding.columns:
            targets[binding.target.names[index]] += gain * curves[result.keyframes.morphs[row]].value(times)
        out[node] = targets
    return out


@pytest.fixture(scope="module")
def examples(tmp_path_factory) -> list[Example]:
    folder = tmp_path_factory.mktemp("consumers")
    items = []
    for path in EXAMPLES:
        result = compile_source(path.read_text("utf-8"), str(path))
        assert result.keyframes.interpolation == "LINEAR"
        glb = folder / f"{path.stem}.glb"
        glb.write_bytes(result.glb)
        keys = result.keyframes.times.astype(float)
        middles = 0.5 * (keys[:-1] + keys[1:])
        middles = middles[np.linspace(0, len(middles) - 1, MIDDLES).astype(int)]
        times = np.unique(np.concatenate([np.linspace(0.0, result.score.duration, UNIFORM), middles]))
        times = np.unique(np.round(times, 6))
        assert len(times) >= 200
        items.append(Example(path.stem, glb, times.tolist(), expected_weights(result, times)))
    assert len(items) == len(EXAMPLES) >= 30
    return items


def node_of(mesh: str, nodes) -> str | None:
    """The glTF node a consumer's mesh object comes from: its name, or that name and a suffix
    (three.js: `_2`, Babylon.js: `_primitive0`); the longest such name."""
    matches = [n for n in nodes if mesh == n or mesh.startswith(n + "_") or mesh.startswith(n + ".")]
    return max(matches, key=len) if matches else None


def compare(consumer: str, examples: list[Example], played) -> None:
    """played(example) -> {mesh name: {target: [value per time]}}; every target of every
    driven node must be there and agree, on each mesh the consumer made of the node (three.js
    and Babylon.js make one per primitive, Blender one per node)."""
    worst, values, expected_count = 0.0, 0, 0
    for example in examples:
        seen = played(example)
        found = set()
        for mesh, targets in seen.items():
            node = node_of(mesh, example.expected)
            if node is None:
                continue
            found.add(node)
            expected_count += len(example.times) * len(example.expected[node])
            for name, expected in example.expected[node].items():
                got = np.asarray(targets[name], dtype=float)
                assert got.shape == expected.shape, (consumer, example.name, mesh, name)
                gap = np.abs(got - expected)
                k = int(np.argmax(gap))
                assert gap[k] < AGREE, (f"{consumer} plays {example.name} {name} as {got[k]:.4f} at "
                                        f"{example.times[k]:.4f} s, the scheduler says {expected[k]:.4f}")
                worst = max(worst, float(gap[k]))
                values += len(got)
        assert found == set(example.expected), f"{consumer} showed no weights for {set(example.expected) - found}"
    assert values == expected_count >= len(examples) * (UNIFORM + MIDDLES // 2)
    record(consumer, len(examples), min(len(e.times) for e in examples), values, worst)


def from_viewer(out: dict, examples: list[Example]):
    by_file = {str(Path(r["file"]).resolve()): r for r in out["results"]}

    def played(example):
        result = by_file[str(example.glb.resolve())]
        assert [s["time"] for s in result["samples"]] == pytest.approx(example.times)
        meshes: dict[str, dict[str, list[float]]] = {}
        for sample in result["samples"]:
            for mesh in sample["meshes"]:
                row = meshes.setdefault(mesh["name"], {})
                for name, value in mesh["influences"].items():
                    row.setdefault(name, []).append(value)
        return meshes
    return played


def viewer_jobs(examples):
    return [{"file": str(e.glb), "times": e.times, "render": False} for e in examples]


def test_three_js_plays_every_example(examples):
    out = jsbridge.viewer_batch(viewer_jobs(examples), timeout=600, engine="three")
    compare(THREE, examples, from_viewer(out, examples))


def test_babylon_js_plays_every_example(examples):
    out = jsbridge.viewer_batch(viewer_jobs(examples), timeout=600, engine="babylon")
    compare(BABYLON, examples, from_viewer(out, examples))


def test_blender_plays_every_example(examples):
    out = bpybridge.blender_batch([{"file": str(e.glb), "times": e.times} for e in examples])
    assert out["blender"].startswith("5.0")
    by_file = {str(Path(r["file"]).resolve()): r for r in out["results"]}

    def played(example):
        result = by_file[str(example.glb.resolve())]
        return {o["name"]: dict(zip(o["keys"], np.asarray(o["values"]).T)) for o in result["objects"]}
    compare(BLENDER, examples, played)
