"""The renderer's CPU skinning (azeec/dev/render.py): the built-in bust posed by its joints.

Pure numpy (no moderngl): the positions a render of a turned head would draw.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from azeec.dev import render

GLB = Path(__file__).resolve().parents[1] / "avatars" / "makehuman-bust.glb"


@pytest.fixture(scope="module")
def model():
    return render.load_model(GLB)


def _yaw(degrees: float):
    a = np.radians(degrees) / 2
    return [0.0, np.sin(a), 0.0, np.cos(a)]


def test_rest_rotations_reproduce_the_unskinned_mesh(model):
    assert model.skin is not None
    names = [model.skin.nodes[j].name for j in model.skin.joints]
    assert {"head", "neck01", "eye.L", "eye.R"} <= set(names)
    rest = {n.name: n.rotation for n in model.skin.nodes if n.name in names}
    unskinned = model.morphed({})
    posed = model.posed({}, rest)
    assert sum(len(p) for p in posed) == sum(len(p) for p in unskinned) > 1000
    for a, b in zip(unskinned, posed):
        assert np.abs(a - b).max() < 1e-5


def test_head_yaw_turns_the_nose_about_the_head_joint(model):
    skin = model.skin
    head = next(i for i, n in enumerate(skin.nodes) if n.name == "head")
    world = np.eye(4)
    chain = []
    i = head
    while i is not None:
        chain.append(i)
        i = skin.nodes[i].parent
    for i in reversed(chain):
        world = world @ skin.nodes[i].local()
    pivot = world[:3, 3]
    face = model.morphed({})[0]
    nose = int(np.argmax(face[:, 2]))
    turned = model.posed({}, {"head": _yaw(20.0)})[0]
    c, s = np.cos(np.radians(20.0)), np.sin(np.radians(20.0))
    expected = pivot + np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ (face[nose] - pivot)
    assert np.abs(turned[nose] - expected).max() < 1e-5
    assert turned[nose][0] - face[nose][0] > 0.04      # the nose tip moves 4 cm and more to the left
    names = [skin.nodes[j].name for j in skin.joints]
    shoulders = model.primitives[0].weights[:, 0] > 0.999
    root = model.primitives[0].joints[:, 0] == names.index("root")
    still = shoulders & root
    assert still.sum() > 10
    assert np.abs(turned[still] - face[still]).max() < 1e-9   # what the root holds stays


def test_unknown_joint_is_an_error(model):
    with pytest.raises(KeyError, match="nosuch"):
        model.posed({}, {"nosuch": [0.0, 0.0, 0.0, 1.0]})
