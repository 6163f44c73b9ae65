"""Write the built-in avatar as one GLB: a mesh with a primitive per part, sparse morph targets,
and (when given) a skin.

Morph deltas are stored as sparse accessors.  With `quantise`, their values are
normalized signed shorts (KHR_mesh_quantization): a delta of d metres is stored as
round(d * 32767), so the step is 1/32767 m (31 um) and deltas up to 1 m fit; and each
target also carries the change of the vertex normals it causes, as normalized signed
bytes on the same sparse indices, so that viewers shade a morphed face (a puffed cheek,
a smile's fold) as its shape, not as the neutral face.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pygltflib as g

from azeec.gltf.container import NORMALIZED_MAX, dequantize
from tools.avatar.mesh import vertex_normals

GENERATOR = "azeec avatar build"
SHORT_MAX = NORMALIZED_MAX[g.SHORT]
ROUGHNESS = {"skin": 0.55, "eyes": 0.08, "teeth": 0.3, "gums": 0.5, "tongue": 0.45}


@dataclass
class Skeleton:
    """Joint nodes in parent-before-child order, their rest positions (world), per-part skinning."""
    names: list[str]
    parents: list[int]             # -1 for the root
    heads: np.ndarray              # (j, 3) joint positions in the bust frame
    joints: dict[str, np.ndarray]  # part -> (n, 4) joint indices
    weights: dict[str, np.ndarray]  # part -> (n, 4) weights, rows sum to 1


def quantise_delta(values: np.ndarray) -> np.ndarray:
    """The int16 a normalized-short accessor stores for each delta (metres)."""
    return np.clip(np.round(values * SHORT_MAX), -SHORT_MAX, SHORT_MAX).astype(np.int16)


def _pad4(b: bytes) -> bytes:
    return b + b"\0" * (-len(b) % 4)


def write_glb(parts: dict, names: list[str], targets: list[dict], path: Path, *, quantise: bool,
              copyright: str, extras: dict, skeleton: Skeleton | None = None) -> dict:
    """targets[k][part] = (indices, values (m, 3) float64 metres) or None (the target does not move
    the part).  Returns size statistics."""
    blob = bytearray()
    views: list = []
    accessors: list = []

    def view(data: bytes, target=None) -> int:
        views.append(g.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(data), target=target))
        blob.extend(_pad4(data))
        return len(views) - 1

    def accessor(**kw) -> int:
        accessors.append(g.Accessor(**kw))
        return len(accessors) - 1

    materials, primitives = [], []
    zero_acc: dict[int, int] = {}
    stats = {"vertices": 0, "triangles": 0, "sparse_entries": 0}
    value_type = g.SHORT if quantise else g.FLOAT
    zero_nrm: dict[int, int] = {}
    for pi, (name, part) in enumerate(parts.items()):
        pos = part.verts.astype(np.float32)
        rest_normals = vertex_normals(part.verts, part.tris)
        nrm = rest_normals.astype(np.float32)
        rgba = np.concatenate([np.round(np.clip(part.colours, 0, 1) * 255), np.full((len(pos), 1), 255)], 1)
        attrs = dict(
            POSITION=accessor(bufferView=view(pos.tobytes(), g.ARRAY_BUFFER), componentType=g.FLOAT,
                              count=len(pos), type=g.VEC3, min=pos.min(0).tolist(), max=pos.max(0).tolist()),
            NORMAL=accessor(bufferView=view(nrm.tobytes(), g.ARRAY_BUFFER), componentType=g.FLOAT,
                            count=len(pos), type=g.VEC3),
            COLOR_0=accessor(bufferView=view(rgba.astype(np.uint8).tobytes(), g.ARRAY_BUFFER),
                             componentType=g.UNSIGNED_BYTE, normalized=True, count=len(pos), type=g.VEC4),
        )
        if skeleton is not None:
            attrs["JOINTS_0"] = accessor(
                bufferView=view(skeleton.joints[name].astype(np.uint8).tobytes(), g.ARRAY_BUFFER),
                componentType=g.UNSIGNED_BYTE, count=len(pos), type=g.VEC4)
            attrs["WEIGHTS_0"] = accessor(
                bufferView=view(skeleton.weights[name].astype(np.uint8).tobytes(), g.ARRAY_BUFFER),
                componentType=g.UNSIGNED_BYTE, normalized=True, count=len(pos), type=g.VEC4)
        a_idx = accessor(bufferView=view(part.tris.astype(np.uint16).tobytes(), g.ELEMENT_ARRAY_BUFFER),
                         componentType=g.UNSIGNED_SHORT, count=part.tris.size, type=g.SCALAR)
        tlist = []
        for k in range(len(names)):
            t = targets[k][name]
            if t is None:
                if len(pos) not in zero_acc:
                    zero = [0] * 3 if quantise else [0.0] * 3
                    zero_acc[len(pos)] = accessor(bufferView=None, byteOffset=None, componentType=value_type,
                                                  normalized=quantise, count=len(pos), type=g.VEC3,
                                                  min=zero, max=zero)
                entry = {"POSITION": zero_acc[len(pos)]}
                if quantise:
                    if len(pos) not in zero_nrm:
                        zero_nrm[len(pos)] = accessor(bufferView=None, byteOffset=None, componentType=g.BYTE,
                                                      normalized=True, count=len(pos), type=g.VEC3)
                    entry["NORMAL"] = zero_nrm[len(pos)]
                tlist.append(entry)
                continue
            idx, val = t
            stored = quantise_delta(val) if quantise else val.astype(np.float32)
            read = dequantize(stored, g.SHORT).astype(np.float32) if quantise else stored
            dense = np.zeros_like(pos)
            dense[idx] = read
            index_view = view(idx.astype(np.uint16).tobytes())
            sparse = g.Sparse(
                count=len(idx),
                indices=g.AccessorSparseIndices(bufferView=index_view, componentType=g.UNSIGNED_SHORT),
                values=g.AccessorSparseValues(bufferView=view(stored.tobytes())),
            )
            if quantise:        # glTF bounds are the stored integers (normalization does not apply)
                lo, hi = stored.min(0).astype(np.int64), stored.max(0).astype(np.int64)
                if len(idx) < len(pos):                   # the vertices the target leaves at zero
                    lo, hi = np.minimum(lo, 0), np.maximum(hi, 0)
                bounds = dict(min=[int(x) for x in lo], max=[int(x) for x in hi])
            else:
                bounds = dict(min=dense.min(0).tolist(), max=dense.max(0).tolist())
            entry = {"POSITION": accessor(bufferView=None, byteOffset=None, componentType=value_type,
                                          normalized=quantise, count=len(pos), type=g.VEC3,
                                          sparse=sparse, **bounds)}
            if quantise:
                turned = vertex_normals(part.verts + dense.astype(np.float64), part.tris) - rest_normals
                qn = np.clip(np.round(turned[idx] * 127.0), -127, 127).astype(np.int8)
                entry["NORMAL"] = accessor(
                    bufferView=None, byteOffset=None, componentType=g.BYTE, normalized=True, count=len(pos),
                    type=g.VEC3, sparse=g.Sparse(count=len(idx), indices=g.AccessorSparseIndices(
                        bufferView=index_view, componentType=g.UNSIGNED_SHORT),
                        values=g.AccessorSparseValues(bufferView=view(qn.tobytes()))))
            tlist.append(entry)
            stats["sparse_entries"] += len(idx)
        materials.append(g.Material(
            name=name,
            pbrMetallicRoughness=g.PbrMetallicRoughness(baseColorFactor=[1.0, 1.0, 1.0, 1.0],
                                                        metallicFactor=0.0, roughnessFactor=ROUGHNESS[name])))
        primitives.append(g.Primitive(attributes=g.Attributes(**attrs), indices=a_idx, material=pi,
                                      mode=g.TRIANGLES, targets=tlist))
        stats["vertices"] += len(pos)
        stats["triangles"] += len(part.tris)

    nodes = [g.Node(name="azee-bust", mesh=0)]
    scene_nodes = [0]
    skins = []
    if skeleton is not None:
        first = len(nodes)
        for j, (jname, parent) in enumerate(zip(skeleton.names, skeleton.parents)):
            rel = skeleton.heads[j] - (skeleton.heads[parent] if parent >= 0 else 0.0)
            nodes.append(g.Node(name=jname, translation=[float(x) for x in rel.astype(np.float32)]))
        for j, parent in enumerate(skeleton.parents):
            if parent >= 0:
                nodes[first + parent].children = (nodes[first + parent].children or []) + [first + j]
        ibm = np.zeros((len(skeleton.names), 4, 4), dtype=np.float32)
        for j in range(len(skeleton.names)):
            m = np.eye(4, dtype=np.float32)
            m[:3, 3] = -skeleton.heads[j].astype(np.float32)
            ibm[j] = m.T                                   # glTF matrices are column-major
        a_ibm = accessor(bufferView=view(ibm.tobytes()), componentType=g.FLOAT, count=len(ibm), type=g.MAT4)
        skins.append(g.Skin(name="azee-bust", joints=list(range(first, first + len(skeleton.names))),
                            skeleton=first, inverseBindMatrices=a_ibm))
        nodes[0].skin = 0
        scene_nodes = [first, 0]

    gl = g.GLTF2(
        asset=g.Asset(version="2.0", generator=GENERATOR, copyright=copyright),
        scene=0,
        scenes=[g.Scene(name="azee-bust", nodes=scene_nodes)],
        nodes=nodes,
        meshes=[g.Mesh(name="azee-bust", primitives=primitives, weights=[0.0] * len(names),
                       extras={"targetNames": list(names), **extras})],
        skins=skins,
        materials=materials,
        accessors=accessors,
        bufferViews=views,
        buffers=[g.Buffer(byteLength=len(blob))],
    )
    if quantise:
        gl.extensionsUsed = ["KHR_mesh_quantization"]
        gl.extensionsRequired = ["KHR_mesh_quantization"]
    gl.set_binary_blob(bytes(blob))
    data = b"".join(gl.save_to_bytes())
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    stats["bytes"] = len(data)
    return stats
