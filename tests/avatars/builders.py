"""Fixture avatars built by test code with pygltflib (not by azeec's exporter).

  arkit_multimesh(path)   Ready-Player-Me-like: ARKit names spread over four meshes
                          (face with two primitives, brows, teeth, tongue), a skin, a
                          textured material with a KHR extension, an idle animation, extras
  gltf_with_bin(folder)   the same avatar as .gltf + external .bin + external .png
  vrm_avatar(path)        VRM 1.0: odd target names, VRMC_vrm expressions with morphTargetBinds

Every mesh is a tiny grid; target k of a mesh lifts vertex k % count by 1 cm in +Z, so
the targets are real and distinct.  The builders return the path.
"""
from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import numpy as np
import pygltflib as g

ARKIT52 = [
    "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
    "cheekPuff", "cheekSquintLeft", "cheekSquintRight",
    "eyeBlinkLeft", "eyeBlinkRight", "eyeLookDownLeft", "eyeLookDownRight", "eyeLookInLeft",
    "eyeLookInRight", "eyeLookOutLeft", "eyeLookOutRight", "eyeLookUpLeft", "eyeLookUpRight",
    "eyeSquintLeft", "eyeSquintRight", "eyeWideLeft", "eyeWideRight",
    "jawForward", "jawLeft", "jawOpen", "jawRight",
    "mouthClose", "mouthDimpleLeft", "mouthDimpleRight", "mouthFrownLeft", "mouthFrownRight",
    "mouthFunnel", "mouthLeft", "mouthLowerDownLeft", "mouthLowerDownRight", "mouthPressLeft",
    "mouthPressRight", "mouthPucker", "mouthRight", "mouthRollLower", "mouthRollUpper",
    "mouthShrugLower", "mouthShrugUpper", "mouthSmileLeft", "mouthSmileRight",
    "mouthStretchLeft", "mouthStretchRight", "mouthUpperUpLeft", "mouthUpperUpRight",
    "noseSneerLeft", "noseSneerRight", "tongueOut",
]
BROWS = ["browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight"]
TEETH = ["jawOpen", "jawForward", "jawLeft", "jawRight", "mouthClose"]
TONGUE = ["tongueOut", "jawOpen"]
FACE = [n for n in ARKIT52 if n not in BROWS and n != "tongueOut"]


def png(width: int = 4, height: int = 4, rgb=(200, 150, 120)) -> bytes:
    raw = b"".join(b"\x00" + bytes(rgb) * width for _ in range(height))

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


class Builder:
    def __init__(self):
        self.gl = g.GLTF2(asset=g.Asset(version="2.0", generator="tests/avatars/builders.py (pygltflib)"))
        self.blob = bytearray()

    def view(self, data: bytes, target: int | None = None) -> int:
        self.blob.extend(b"\x00" * (-len(self.blob) % 4))
        self.gl.bufferViews.append(g.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(data),
                                                target=target))
        self.blob.extend(data)
        return len(self.gl.bufferViews) - 1

    def accessor(self, array: np.ndarray, kind: str, component=g.FLOAT, bounds=False, target=None) -> int:
        view = self.view(array.tobytes(), target)
        acc = g.Accessor(bufferView=view, componentType=component, count=len(array), type=kind)
        if bounds:
            flat = array.reshape(len(array), -1)
            acc.min, acc.max = flat.min(axis=0).tolist(), flat.max(axis=0).tolist()
        self.gl.accessors.append(acc)
        return len(self.gl.accessors) - 1

    def grid_mesh(self, name: str, targets: list[str], materials: list[int], skinned: bool = False,
                  offset=(0.0, 0.0, 0.0)) -> int:
        n = 3
        xs, ys = np.meshgrid(np.linspace(-0.05, 0.05, n), np.linspace(-0.05, 0.05, n))
        pos = (np.stack([xs.ravel(), ys.ravel(), np.zeros(n * n)], axis=1) + offset).astype(np.float32)
        quads = [(r * n + c, r * n + c + 1, (r + 1) * n + c + 1, (r + 1) * n + c)
                 for r in range(n - 1) for c in range(n - 1)]
        tris = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], dtype=np.uint16)
        position = self.accessor(pos, g.VEC3, bounds=True, target=g.ARRAY_BUFFER)
        uv = self.accessor((pos[:, :2] * 10 + 0.5).astype(np.float32), g.VEC2, target=g.ARRAY_BUFFER)
        extra = {}
        if skinned:
            joints = np.zeros((len(pos), 4), dtype=np.uint8)
            joints[:, 0] = 1
            weights = np.zeros((len(pos), 4), dtype=np.float32)
            weights[:, 0] = 1.0
            extra = {"JOINTS_0": self.accessor(joints, g.VEC4, g.UNSIGNED_BYTE, target=g.ARRAY_BUFFER),
                     "WEIGHTS_0": self.accessor(weights, g.VEC4, target=g.ARRAY_BUFFER)}
        deltas = []
        for k in range(len(targets)):
            d = np.zeros_like(pos)
            d[k % len(pos), 2] = 0.01 * (1 + k // len(pos))
            deltas.append(self.accessor(d, g.VEC3, bounds=True, target=g.ARRAY_BUFFER))
        primitives = []
        half = len(tris) // len(materials)
        for i, material in enumerate(materials):
            part = tris[i * half:(i + 1) * half] if i < len(materials) - 1 else tris[i * half:]
            indices = self.accessor(part.reshape(-1), g.SCALAR, g.UNSIGNED_SHORT, target=g.ELEMENT_ARRAY_BUFFER)
            primitives.append(g.Primitive(attributes=g.Attributes(POSITION=position, TEXCOORD_0=uv, **extra),
                                          indices=indices, material=material,
                                          targets=[{"POSITION": d} for d in deltas]))
        self.gl.meshes.append(g.Mesh(name=name, primitives=primitives, weights=[0.0] * len(targets),
                                     extras={"targetNames": list(targets)}))
        return len(self.gl.meshes) - 1

    def node(self, **fields) -> int:
        self.gl.nodes.append(g.Node(**fields))
        return len(self.gl.nodes) - 1

    def finish(self) -> g.GLTF2:
        for acc in self.gl.accessors:
            if acc.bufferView is None:
                acc.byteOffset = None
        self.blob.extend(b"\x00" * (-len(self.blob) % 4))
        self.gl.buffers = [g.Buffer(byteLength=len(self.blob))]
        self.gl.set_binary_blob(bytes(self.blob))
        return self.gl


def _arkit_document() -> Builder:
    b = Builder()
    gl = b.gl
    image_view = b.view(png())
    gl.images = [g.Image(name="skin", bufferView=image_view, mimeType="image/png")]
    gl.samplers = [g.Sampler(magFilter=g.LINEAR, minFilter=g.LINEAR)]
    gl.textures = [g.Texture(source=0, sampler=0)]
    gl.materials = [
        g.Material(name="Wolf3D_Skin", pbrMetallicRoughness=g.PbrMetallicRoughness(
            baseColorTexture=g.TextureInfo(index=0)), extras={"vendor": "test"},
            extensions={"KHR_materials_emissive_strength": {"emissiveStrength": 1.5}}, emissiveFactor=[0.1, 0, 0]),
        g.Material(name="Wolf3D_Lips"),
        g.Material(name="Wolf3D_Teeth"),
    ]
    gl.extensionsUsed = ["KHR_materials_emissive_strength"]
    face = b.grid_mesh("Wolf3D_Head", FACE, [0, 1], skinned=True)
    brows = b.grid_mesh("Wolf3D_Brows", BROWS, [0], offset=(0, 0.08, 0.01))
    teeth = b.grid_mesh("Wolf3D_Teeth", TEETH, [2], offset=(0, -0.05, -0.01))
    tongue = b.grid_mesh("Wolf3D_Tongue", TONGUE, [1], offset=(0, -0.05, -0.02))
    hips = b.node(name="Hips", children=[])
    head_bone = b.node(name="Head", translation=[0.0, 0.1, 0.0])
    gl.nodes[hips].children = [head_bone]
    mesh_nodes = [b.node(name="Wolf3D_Head", mesh=face, skin=0),
                  b.node(name="Wolf3D_Brows", mesh=brows, extras={"role": "brows"}),
                  b.node(name="Wolf3D_Teeth", mesh=teeth),
                  b.node(name="Wolf3D_Tongue", mesh=tongue)]
    armature = b.node(name="Armature", children=[hips])
    ibm = b.accessor(np.stack([np.eye(4, dtype=np.float32).T.ravel()] * 2), g.MAT4)
    gl.skins = [g.Skin(name="Rig", joints=[hips, head_bone], inverseBindMatrices=ibm, skeleton=hips)]
    times = np.array([0.0, 0.5, 1.0], dtype=np.float32)
    tin = b.accessor(times, g.SCALAR, bounds=True)
    tout = b.accessor(np.array([[0, 0.1, 0], [0, 0.12, 0], [0, 0.1, 0]], dtype=np.float32), g.VEC3)
    gl.animations = [g.Animation(name="Idle", samplers=[g.AnimationSampler(input=tin, output=tout)],
                                 channels=[g.AnimationChannel(sampler=0, target=g.AnimationChannelTarget(
                                     node=head_bone, path="translation"))])]
    gl.scenes = [g.Scene(name="Scene", nodes=[armature, *mesh_nodes])]
    gl.scene = 0
    return b


def arkit_multimesh(path: Path) -> Path:
    b = _arkit_document()
    gl = b.finish()
    gl.asset.extras = {"author": "tests"}
    gl.save_binary(str(path))
    return Path(path)


def gltf_with_bin(folder: Path, bin_uri: str = "avatar.bin", image_uri: str = "textures/skin.png") -> Path:
    """avatar.gltf + avatar.bin + textures/skin.png in `folder` (URIs as given, for the refusal tests)."""
    folder = Path(folder)
    (folder / "textures").mkdir(parents=True, exist_ok=True)
    b = _arkit_document()
    gl = b.finish()
    doc = json.loads(gl.to_json())
    blob = bytes(b.blob)
    image = doc["images"][0]
    view = doc["bufferViews"][image.pop("bufferView")]
    image.pop("mimeType")
    image["uri"] = image_uri
    (folder / "textures" / "skin.png").write_bytes(blob[view["byteOffset"]:view["byteOffset"] + view["byteLength"]])
    doc["buffers"] = [{"uri": bin_uri, "byteLength": len(blob)}]
    doc["asset"]["extras"] = {"author": "tests"}
    doc["nodes"][0]["extras"] = {"unknownToAzeec": [1, 2, 3]}
    (folder / "avatar.bin").write_bytes(blob)
    out = folder / "avatar.gltf"
    out.write_text(json.dumps(doc, indent=1))
    return out


VRM_TARGETS = ["Fcl_EYE_Close", "Fcl_EYE_Close_L", "Fcl_EYE_Close_R", "Fcl_MTH_A", "Fcl_ALL_Joy"]


def vrm_avatar(path: Path) -> Path:
    b = Builder()
    b.gl.materials = [g.Material(name="Face")]
    mesh = b.grid_mesh("Face", VRM_TARGETS, [0])
    node = b.node(name="Face", mesh=mesh)
    b.gl.scenes = [g.Scene(nodes=[node])]
    b.gl.scene = 0
    gl = b.finish()
    preset = {name: {"morphTargetBinds": [{"node": node, "index": i, "weight": 1.0}]}
              for name, i in (("blink", 0), ("blinkLeft", 1), ("blinkRight", 2), ("aa", 3), ("happy", 4))}
    gl.extensionsUsed = ["VRMC_vrm"]
    gl.extensions = {"VRMC_vrm": {"specVersion": "1.0", "meta": {"name": "test", "licenseUrl": "https://x",
                                                                 "avatarPermission": "everyone"},
                                  "expressions": {"preset": preset}}}
    gl.save_binary(str(path))
    return Path(path)
