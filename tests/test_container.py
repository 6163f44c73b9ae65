"""The glTF container (azeec/gltf/container.py): a GLB written and read back, and accessors
decoded as the glTF spec says: interleaved (byteStride), normalized integers (as
KHR_mesh_quantization stores positions), sparse over zeros and over a bufferView."""
from __future__ import annotations

import struct

import numpy as np
import pytest

import jsbridge
from azeec.base.diagnostics import CompileError
from azeec.gltf import container

# Four vertices, interleaved: a normalized short VEC3 position (6 bytes, padded to 8) and a
# normalized unsigned byte VEC4 colour (4 bytes): a stride of 12.
SHORTS = np.array([[32767, 0, -32767], [16384, -16384, 0], [-32768, 1, 2], [0, 0, 0]], np.int16)
BYTES = np.array([[255, 0, 51, 255], [0, 255, 102, 255], [128, 128, 128, 255], [1, 2, 3, 4]], np.uint8)


def document() -> tuple[dict, bytes]:
    rows = b"".join(SHORTS[i].tobytes() + b"\0\0" + BYTES[i].tobytes() for i in range(4))
    indices = np.array([1, 3], np.uint16).tobytes()
    values = np.array([[0.5, 0.25, -1.0], [2.0, 0.0, 4.0]], np.float32).tobytes()
    blob = rows + indices + values
    views = [{"buffer": 0, "byteOffset": 0, "byteLength": len(rows), "byteStride": 12, "target": 34962},
             {"buffer": 0, "byteOffset": len(rows), "byteLength": len(indices)},
             {"buffer": 0, "byteOffset": len(rows) + len(indices), "byteLength": len(values)}]
    sparse = {"count": 2, "indices": {"bufferView": 1, "componentType": 5123}, "values": {"bufferView": 2}}
    accessors = [
        {"bufferView": 0, "componentType": 5122, "normalized": True, "count": 4, "type": "VEC3",
         "min": [-32768, -16384, -32767], "max": [32767, 1, 2]},
        {"bufferView": 0, "byteOffset": 8, "componentType": 5121, "normalized": True, "count": 4, "type": "VEC4"},
        {"componentType": 5126, "count": 4, "type": "VEC3", "sparse": sparse, "min": [0, 0, -1], "max": [2, 0.25, 4]},
    ]
    gltf = {"asset": {"version": "2.0"}, "extensionsUsed": ["KHR_mesh_quantization"],
            "extensionsRequired": ["KHR_mesh_quantization"],
            "buffers": [{"byteLength": len(blob)}], "bufferViews": views, "accessors": accessors,
            "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "COLOR_0": 1}, "mode": 0,
                                        "targets": [{"POSITION": 2}]}], "weights": [0.0]}],
            "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}], "scene": 0}
    return gltf, blob


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    gltf, blob = document()
    path = tmp_path_factory.mktemp("container") / "c.glb"
    path.write_bytes(container.glb_bytes(gltf, [blob[:40], blob[40:]]))
    return path


def test_the_written_glb_is_valid_gltf(written):
    assert jsbridge.assert_valid(written)["numErrors"] == 0


def test_the_glb_reads_back_as_written(written):
    raw = written.read_bytes()
    assert raw[:4] == b"glTF" and struct.unpack_from("<II", raw, 4) == (2, len(raw))
    assert container.glb_problems(raw, "c.glb") == []
    doc = container.read_glb(raw)
    gltf, blob = document()
    assert doc.gltf == gltf and doc.blob[:len(blob)] == blob and len(doc.blob) % 4 == 0


def test_interleaved_normalized_and_sparse_accessors(written):
    doc = container.read_glb(written.read_bytes())
    position = container.accessor_array(doc.gltf, doc.blob, 0)
    assert position.tolist() == [[1.0, 0.0, -1.0], [16384 / 32767, -16384 / 32767, 0.0],
                                 [-1.0, 1 / 32767, 2 / 32767], [0.0, 0.0, 0.0]]    # -32768 clamps to -1
    colour = container.accessor_array(doc.gltf, doc.blob, 1)
    assert colour.tolist() == (BYTES / 255.0).tolist()
    stored = container.decode(doc.gltf["accessors"][0], doc.gltf["bufferViews"], doc.blob, normalize=False)
    assert stored.tolist() == SHORTS.tolist()
    target = container.accessor_array(doc.gltf, doc.blob, 2)
    assert target.tolist() == [[0, 0, 0], [0.5, 0.25, -1.0], [0, 0, 0], [2.0, 0.0, 4.0]]


@pytest.mark.parametrize("uri, why", [
    ("/etc/passwd", "absolute paths are not followed"),
    ("C:/x.bin", "absolute paths are not followed"),
    ("https://example.com/x.bin", "the 'https' scheme is not followed"),
    ("a/../../x.bin", "it points outside the avatar's folder"),
    ("x%00.bin", "it holds a NUL character"),
    ("data:application/octet-stream;base64,AAAA", None),
    ("textures/../skin.png", None),
])
def test_the_uri_policy(uri, why):
    problem = container.uri_problem(uri)
    assert (problem is None) if why is None else problem.startswith(why)


def test_a_truncated_glb_is_refused(written):
    raw = written.read_bytes()
    (d,) = container.glb_problems(raw[:-4], "c.glb")
    assert d.code == "E503" and f"declares {len(raw)} bytes, the file has {len(raw) - 4}" in d.message
    with pytest.raises(CompileError) as caught:
        container.split(b"glTF" + struct.pack("<II", 2, 16) + b"\0" * 4, "c.glb")
    assert caught.value.diagnostics[0].code == "E501"
