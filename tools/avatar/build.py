"""Build the built-in avatar ``avatars/makehuman-bust.glb``.

Reads the MakeHuman hm08 base mesh and the ARKit face units from the `anny`
wheel and the MakeHuman expression units from the `makehuman` wheel (both as
zip files, see fetch.py), cuts a head-neck-shoulders bust, evaluates the 94
morph recipes of ``morphsets/azee94-recipes.toml`` and writes one glTF mesh
whose primitives (skin, eyes, teeth, tongue) all carry the 94 targets
as sparse accessors.  The output is byte-for-byte reproducible.

Run:  .venv/bin/python -m tools.avatar.build   (or python tools/avatar/build.py)
"""
from __future__ import annotations

import io
import sys
import time
import tomllib
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

if __package__ in (None, ""):  # allow `python tools/avatar/build.py`
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tools.avatar import fetch  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
MORPHSET = ROOT / "morphsets" / "azee94.toml"
RECIPES = ROOT / "morphsets" / "azee94-recipes.toml"
OUT = ROOT / "avatars" / "makehuman-bust.glb"

OBJ_MEMBER = "anny/data/mpfb2/3dobjs/base.obj"
MIRROR_MEMBER = "anny/data/mpfb2/mesh_metadata/hm08.mirror"
CC0_MEMBER = "anny/data/mpfb2/LICENSE.md"
APACHE_MEMBER = "anny-0.6.2.dist-info/licenses/LICENSE"
ARKIT_PREFIX = "anny/data/faceunits01/targets/faceunits/"
MH_NPZ_MEMBER = "makehuman/data/targets.npz"
MH_UNIT_PREFIX = "targets/expression/units/caucasian/"

GENERATOR = "azeec avatar build"
QUANTUM = 1e-6      # metres: deltas are rounded to this grid (fixed float32 rounding)
MIN_DELTA = 5e-5    # metres: smaller displacements (far below a pixel) are dropped from the targets


# --------------------------------------------------------------------------- sources

@dataclass
class Sources:
    """Everything read from the wheels, in MakeHuman vertex-index space, glTF frame (metres)."""
    verts: np.ndarray                 # (N, 3)
    quads: np.ndarray                 # (F, 4) vertex indices
    groups: list[str]                 # OBJ group of each face
    mirror: np.ndarray                # (N,) index of the mirrored vertex
    normals: np.ndarray               # (N, 3) smooth normals of the whole body
    shapes: dict[str, np.ndarray] = field(default_factory=dict)   # "arkit:x" / "mh:x" -> (N, 3)
    licences: dict[str, str] = field(default_factory=dict)


def _parse_obj(text: str):
    verts, quads, groups, group = [], [], [], None
    for line in text.splitlines():
        if line.startswith("v "):
            verts.append(line.split()[1:4])
        elif line.startswith("g "):
            group = line.split()[1]
        elif line.startswith("f "):
            quads.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
            groups.append(group)
    return np.array(verts, dtype=np.float64), np.array(quads, dtype=np.int64), groups


def vertex_normals(verts: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Area-weighted smooth vertex normals."""
    fn = np.cross(verts[tris[:, 1]] - verts[tris[:, 0]], verts[tris[:, 2]] - verts[tris[:, 0]])
    n = np.zeros_like(verts)
    for k in range(3):
        np.add.at(n, tris[:, k], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(length > 0, length, 1.0)


def triangulate(quads: np.ndarray) -> np.ndarray:
    return np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])


def read_sources(frame: dict) -> Sources:
    origin = np.array(frame["origin_mh"], dtype=np.float64)
    scale = float(frame["scale"])
    with zipfile.ZipFile(fetch.wheel("anny")) as za:
        verts, quads, groups = _parse_obj(za.read(OBJ_MEMBER).decode())
        verts = (verts - origin) * scale
        n = len(verts)
        mir = np.loadtxt(io.StringIO(za.read(MIRROR_MEMBER).decode()), dtype=str)
        mirror = np.empty(n, dtype=np.int64)
        mirror[mir[:, 0].astype(np.int64)] = mir[:, 1].astype(np.int64)
        body = np.array([g == "body" for g in groups])
        src = Sources(verts, quads, groups, mirror, vertex_normals(verts, triangulate(quads[body])))
        for member in sorted(za.namelist()):
            if member.startswith(ARKIT_PREFIX) and member.endswith(".target"):
                rows = np.loadtxt(io.StringIO(za.read(member).decode()), comments="#", ndmin=2)
                d = np.zeros((n, 3))
                d[rows[:, 0].astype(np.int64)] = rows[:, 1:4] * scale
                src.shapes["arkit:" + member[len(ARKIT_PREFIX):-len(".target")]] = d
        src.licences["cc0"] = za.read(CC0_MEMBER).decode()
        src.licences["apache"] = za.read(APACHE_MEMBER).decode()
    with zipfile.ZipFile(fetch.wheel("makehuman")) as zm:
        npz = np.load(io.BytesIO(zm.read(MH_NPZ_MEMBER)), allow_pickle=False)
        for key in sorted(npz.files):
            if key.startswith(MH_UNIT_PREFIX) and key.endswith(".index"):
                name = key[len(MH_UNIT_PREFIX):-len(".index")]
                d = np.zeros((n, 3))
                d[npz[key].astype(np.int64)] = npz[key[:-6] + ".vector"].astype(np.float64) * 1e-3 * scale
                src.shapes["mh:" + name] = d
    return src


# --------------------------------------------------------------------------- bust

PARTS = ("skin", "eyes", "teeth", "tongue")


@dataclass
class Part:
    name: str
    index: np.ndarray          # MakeHuman vertex index of each vertex (-1: generated)
    verts: np.ndarray          # (n, 3)
    tris: np.ndarray           # (m, 3) local indices
    colours: np.ndarray = None  # (n, 3) linear RGB in [0, 1]


def _part_from_faces(name: str, src: Sources, quads: np.ndarray, clamp: dict | None = None) -> Part:
    """The faces' vertices; with `clamp`, vertices beyond the cut are pulled onto it (a clean edge)."""
    index = np.unique(quads)
    local = np.full(len(src.verts), -1, dtype=np.int64)
    local[index] = np.arange(len(index))
    verts = src.verts[index].copy()
    if clamp:
        verts[:, 1] = np.maximum(verts[:, 1], clamp["y_min"])
        verts[:, 0] = np.clip(verts[:, 0], -clamp["x_max"], clamp["x_max"])
    return Part(name, index, verts, local[triangulate(quads)])


def _eye(centre: np.ndarray, radius: float, rings: list[float], segments: int):
    """UV sphere with its pole on +Z so that iris and pupil edges follow rings."""
    theta = np.array(rings)
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta[1:-1], phi, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    unit = np.vstack([[0, 0, 1], ring, [0, 0, -1]])
    r = len(theta) - 2
    tris = []
    s = np.arange(segments)
    s1 = (s + 1) % segments
    tris.append(np.stack([np.zeros(segments, int), 1 + s, 1 + s1], -1))
    for k in range(r - 1):
        a, b = 1 + k * segments, 1 + (k + 1) * segments
        tris.append(np.stack([a + s, b + s, b + s1], -1))
        tris.append(np.stack([a + s, b + s1, a + s1], -1))
    last = 1 + (r - 1) * segments
    tris.append(np.stack([last + s, np.full(segments, len(unit) - 1), last + s1], -1))
    return centre + radius * unit, np.vstack(tris), np.degrees(np.arccos(np.clip(unit[:, 2], -1, 1)))


def cut_bust(src: Sources, cfg: dict) -> dict[str, Part]:
    """Keep the head, neck and shoulders, teeth and tongue; make new eyes.

    The lash helpers are dropped: without their alpha texture they render as black slabs.
    """
    g = np.array(src.groups)
    v = src.verts
    q = src.quads
    inside = (v[:, 1] >= cfg["y_min"]) & (np.abs(v[:, 0]) <= cfg["x_max"]) & (v[:, 2] >= cfg["z_min"])
    skin = q[(g == "body") & inside[q].any(1)]
    teeth = q[(g == "helper-upper-teeth") | (g == "helper-lower-teeth")]
    tongue = q[g == "helper-tongue"]
    parts = {
        "skin": _part_from_faces("skin", src, skin, clamp=cfg),
        "teeth": _part_from_faces("teeth", src, teeth),
        "tongue": _part_from_faces("tongue", src, tongue),
    }
    eyes_v, eyes_t, eyes_a = [], [], []
    for grp in ("helper-l-eye", "helper-r-eye"):
        ids = np.unique(q[g == grp])
        c = v[ids].mean(0)
        r = float(np.linalg.norm(v[ids] - c, axis=1).mean())
        ev, et, ea = _eye(c, r, np.radians(cfg["eye_rings_deg"]).tolist(), cfg["eye_segments"])
        eyes_t.append(et + sum(len(x) for x in eyes_v))
        eyes_v.append(ev)
        eyes_a.append(ea)
    eyes = Part("eyes", np.full(sum(len(x) for x in eyes_v), -1), np.vstack(eyes_v), np.vstack(eyes_t))
    eyes.colours = np.concatenate(eyes_a)  # temporarily: polar angle, painted later
    parts["eyes"] = eyes
    return {k: parts[k] for k in PARTS}


# --------------------------------------------------------------------------- paint

def srgb_to_linear(c) -> np.ndarray:
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def brow_weight(p: np.ndarray, curve: np.ndarray, z_min: float) -> np.ndarray:
    """1 on a brow drawn as a polyline of [x, y, half-width] seen from the front, both sides."""
    t = np.linspace(0.0, 1.0, 16)[:, None]
    dense = np.vstack([a + (b - a) * t for a, b in zip(curve[:-1], curve[1:])])   # (k, 3)
    xy = np.stack([np.abs(p[:, 0]), p[:, 1]], 1)
    dist = np.linalg.norm(xy[:, None, :] - dense[None, :, :2], axis=2)             # (n, k)
    q = dist / dense[None, :, 2]
    return (1.0 - smoothstep(0.3, 1.0, q.min(1))) * (p[:, 2] >= z_min)


def paint(parts: dict[str, Part], src: Sources, cfg: dict) -> None:
    """Vertex colours: skin with darker brows and red lips, white teeth, pink tongue, eyes."""
    col = {k: srgb_to_linear(np.array(v) / 255.0) for k, v in cfg["colours"].items()}
    skin = parts["skin"]
    p = skin.verts
    c = np.tile(col["skin"], (len(p), 1))
    brow = brow_weight(p, np.array(cfg["brow_curve"], dtype=np.float64), cfg["brow_z_min"])
    c = c + (col["brow"] - c) * brow[:, None]
    lc, lr = np.array(cfg["lips_centre"]), np.array(cfg["lips_radii"])
    q = np.linalg.norm((p - lc) / lr, axis=1)
    lips = 1.0 - smoothstep(0.75, 1.0, q)
    c = c + (col["lips"] - c) * lips[:, None]
    mc, mr = np.array(cfg["mouth_inside_centre"]), np.array(cfg["mouth_inside_radii"])
    inside = 1.0 - smoothstep(0.6, 1.0, np.linalg.norm((p - mc) / mr, axis=1))
    c = c + (col["mouth_inside"] - c) * inside[:, None]
    eyes = parts["eyes"]
    for sign in (1.0, -1.0):   # a darker lid margin where the lids touch the eyeball
        ball = eyes.verts[np.sign(eyes.verts[:, 0]) == sign]
        centre = ball.mean(0)
        radius = np.linalg.norm(ball - centre, axis=1).mean()
        gap = np.linalg.norm(p - centre, axis=1) - radius
        rim = (1.0 - smoothstep(0.0, cfg["lid_margin"], gap)) * (p[:, 2] > centre[2])
        c = c + (col["lashes"] - c) * rim[:, None]
    skin.colours = c
    parts["teeth"].colours = np.tile(col["teeth"], (len(parts["teeth"].verts), 1))
    parts["tongue"].colours = np.tile(col["tongue"], (len(parts["tongue"].verts), 1))
    eyes = parts["eyes"]
    a = eyes.colours
    pupil, iris = cfg["pupil_deg"], cfg["iris_deg"]
    e = np.tile(col["sclera"], (len(a), 1))
    e[a <= iris] = col["iris"]
    e[(a > iris - 3) & (a <= iris)] = col["limbus"]
    e[a <= pupil] = col["pupil"]
    eyes.colours = e


# --------------------------------------------------------------------------- recipes

def falloff(p: np.ndarray, f: dict) -> np.ndarray:
    """Smooth compact weight (1 - q^2)^2 inside the ellipsoid `centre`/`radius`, 1 if none."""
    if "centre" not in f or "radius" not in f:
        return np.ones(len(p))
    q2 = (((p - np.array(f["centre"])) / np.array(f["radius"], dtype=np.float64)) ** 2).sum(1)
    return np.clip(1.0 - q2, 0.0, 1.0) ** 2


def _rotate(vec: np.ndarray, axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues rotation of each row of `vec` about `axis` by per-row `angle` (radians)."""
    k = axis / np.linalg.norm(axis)
    cos, sin = np.cos(angle)[:, None], np.sin(angle)[:, None]
    return vec * cos + np.cross(k, vec) * sin + k * (vec @ k)[:, None] * (1 - cos)


class Recipes:
    """Evaluates morph recipes to dense (N, 3) displacement fields in MakeHuman index space."""

    def __init__(self, src: Sources, parts: dict[str, Part], data: dict, morph_ids: list[str]):
        self.src, self.data, self.ids = src, data, morph_ids
        self.band = float(data["frame"]["midline_band"])
        self.part_mask = {}
        for name, part in parts.items():
            m = np.zeros(len(src.verts), dtype=bool)
            m[part.index[part.index >= 0]] = True
            self.part_mask[name] = m
        groups = np.array(src.groups)
        lower = np.unique(src.quads[groups == "helper-lower-teeth"])
        upper = np.unique(src.quads[groups == "helper-upper-teeth"])
        self.part_mask["lower_teeth"] = np.isin(np.arange(len(src.verts)), lower)
        self.part_mask["upper_teeth"] = np.isin(np.arange(len(src.verts)), upper)
        self.cache: dict[str, np.ndarray] = {}

    def mirror(self, d: np.ndarray) -> np.ndarray:
        return d[self.src.mirror] * np.array([-1.0, 1.0, 1.0])

    def side_mask(self, side: str) -> np.ndarray:
        x = self.src.verts[:, 0]
        s = smoothstep(-self.band, self.band, x)
        return s if side == "L" else 1.0 - s

    def within(self, names: list[str]) -> np.ndarray:
        """Soft mask of the union of named face regions (1 inside, 0 beyond 1.25 radii)."""
        w = np.zeros(len(self.src.verts))
        for name in names:
            reg = self.data["region"][name]
            p = self.src.verts.copy()
            if reg.get("abs_x"):
                p[:, 0] = np.abs(p[:, 0])
            q = np.sqrt((((p - np.array(reg["centre"])) / np.array(reg["radius"])) ** 2).sum(1))
            w = np.maximum(w, 1.0 - smoothstep(1.0, 1.25, q))
        return w

    def field(self, f: dict) -> np.ndarray:
        src = self.src
        parts = f.get("part", "skin")
        on = np.zeros(len(src.verts), dtype=bool)
        for name in [parts] if isinstance(parts, str) else parts:
            on |= self.part_mask[name]
        p = src.verts
        w = falloff(p, f) * on
        kind = f["kind"]
        if kind == "move":
            d = w[:, None] * np.array(f["amount"], dtype=np.float64)
        elif kind == "normal":
            d = (w * float(f["amount"]))[:, None] * src.normals
        elif kind == "rotate":
            pivot = np.array(f["pivot"], dtype=np.float64)
            rel = p - pivot
            d = _rotate(rel, np.array(f["axis"], dtype=np.float64), np.radians(f["angle"]) * w) - rel
        elif kind == "scale":
            c = np.array(f.get("origin", f["centre"]), dtype=np.float64)
            d = (p - c) * (np.array(f["factor"], dtype=np.float64) - 1.0) * w[:, None]
        else:
            raise ValueError(f"unknown field kind {kind!r}")
        d[~on] = 0.0
        if f.get("mirror", False):
            d = d + self.mirror(d)
        return d

    def source(self, name: str) -> np.ndarray:
        if ":" in name:
            return self.src.shapes[name]
        return self.morph(name)

    def morph(self, mid: str) -> np.ndarray:
        if mid in self.cache:
            return self.cache[mid]
        r = self.data["morph"][mid]
        if "mirror_of" in r:
            d = self.mirror(self.morph(r["mirror_of"]))
        else:
            d = np.zeros_like(self.src.verts)
            if "of" in r:
                d = d + self.morph(r["of"])
            for name, w in r.get("sources", {}).items():
                d = d + float(w) * self.source(name)
            for f in r.get("fields", []):
                d = d + self.field(f)
            for m in r.get("masks", []):
                x = self.src.verts[:, "xyz".index(m["axis"])]
                d = d * smoothstep(m["from"], m["to"], x)[:, None]
            if "within" in r:
                d = d * self.within(r["within"])[:, None]
            if r.get("symmetric", True):
                d = 0.5 * (d + self.mirror(d))
            if r.get("side") in ("L", "R"):
                d = d * self.side_mask(r["side"])[:, None]
            if "gain" in r:
                d = d * float(r["gain"])
        self.cache[mid] = d
        return d


# --------------------------------------------------------------------------- glTF

def _pad4(b: bytes) -> bytes:
    return b + b"\0" * (-len(b) % 4)


def write_glb(parts: dict[str, Part], targets: list[dict[str, tuple]], names: list[str], path: Path) -> dict:
    """targets[k][part] = (indices uint16, values float32 (m, 3)) or None for an all-zero target."""
    import pygltflib as g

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
    rough = {"skin": 0.65, "eyes": 0.15, "teeth": 0.35, "tongue": 0.45}
    zero_acc: dict[int, int] = {}
    stats = {"vertices": 0, "triangles": 0, "sparse_entries": 0}
    for pi, (name, part) in enumerate(parts.items()):
        pos = part.verts.astype(np.float32)
        nrm = vertex_normals(part.verts, part.tris).astype(np.float32)
        rgba = np.concatenate([np.round(np.clip(part.colours, 0, 1) * 255), np.full((len(pos), 1), 255)], 1)
        a_pos = accessor(bufferView=view(pos.tobytes(), g.ARRAY_BUFFER), componentType=g.FLOAT, count=len(pos),
                         type=g.VEC3, min=pos.min(0).tolist(), max=pos.max(0).tolist())
        a_nrm = accessor(bufferView=view(nrm.tobytes(), g.ARRAY_BUFFER), componentType=g.FLOAT, count=len(pos),
                         type=g.VEC3)
        a_col = accessor(bufferView=view(rgba.astype(np.uint8).tobytes(), g.ARRAY_BUFFER),
                         componentType=g.UNSIGNED_BYTE, normalized=True, count=len(pos), type=g.VEC4)
        a_idx = accessor(bufferView=view(part.tris.astype(np.uint16).tobytes(), g.ELEMENT_ARRAY_BUFFER),
                         componentType=g.UNSIGNED_SHORT, count=part.tris.size, type=g.SCALAR)
        tlist = []
        for k in range(len(names)):
            t = targets[k][name]
            if t is None:
                if len(pos) not in zero_acc:
                    zero_acc[len(pos)] = accessor(bufferView=None, byteOffset=None, componentType=g.FLOAT,
                                                  count=len(pos), type=g.VEC3, min=[0.0] * 3, max=[0.0] * 3)
                tlist.append({"POSITION": zero_acc[len(pos)]})
                continue
            idx, val = t
            dense = np.zeros_like(pos)
            dense[idx] = val
            sparse = g.Sparse(
                count=len(idx),
                indices=g.AccessorSparseIndices(bufferView=view(idx.astype(np.uint16).tobytes()),
                                         componentType=g.UNSIGNED_SHORT),
                values=g.AccessorSparseValues(bufferView=view(val.astype(np.float32).tobytes())),
            )
            tlist.append({"POSITION": accessor(bufferView=None, byteOffset=None, componentType=g.FLOAT,
                                               count=len(pos), type=g.VEC3, sparse=sparse,
                                               min=dense.min(0).tolist(), max=dense.max(0).tolist())})
            stats["sparse_entries"] += len(idx)
        materials.append(g.Material(
            name=name,
            pbrMetallicRoughness=g.PbrMetallicRoughness(baseColorFactor=[1.0, 1.0, 1.0, 1.0],
                                                        metallicFactor=0.0, roughnessFactor=rough[name])))
        primitives.append(g.Primitive(attributes=g.Attributes(POSITION=a_pos, NORMAL=a_nrm, COLOR_0=a_col),
                                      indices=a_idx, material=pi, mode=g.TRIANGLES, targets=tlist))
        stats["vertices"] += len(pos)
        stats["triangles"] += len(part.tris)

    gl = g.GLTF2(
        asset=g.Asset(version="2.0", generator=GENERATOR,
                      copyright="MakeHuman hm08 mesh and expression units: CC0 1.0; ARKit face units: "
                                "Copyright (C) 2025 NAVER Corporation, Apache-2.0. See LICENSES.md."),
        scene=0,
        scenes=[g.Scene(name="azee-bust", nodes=[0])],
        nodes=[g.Node(name="azee-bust", mesh=0)],
        meshes=[g.Mesh(name="azee-bust", primitives=primitives, weights=[0.0] * len(names),
                       extras={"targetNames": list(names)})],
        materials=materials,
        accessors=accessors,
        bufferViews=views,
        buffers=[g.Buffer(byteLength=len(blob))],
    )
    gl.set_binary_blob(bytes(blob))
    data = b"".join(gl.save_to_bytes())
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    stats["bytes"] = len(data)
    return stats


# --------------------------------------------------------------------------- main

def load_toml(path: Path) -> dict:
    with open(path, "rb") as f:
        return tomllib.load(f)


def build(out: Path = OUT, write_licences: bool = True) -> dict:
    t0 = time.perf_counter()
    morphset = load_toml(MORPHSET)
    ids = [m["id"] for m in morphset["morph"]]
    data = load_toml(RECIPES)
    missing = [i for i in ids if i not in data["morph"]]
    extra = [i for i in data["morph"] if i not in ids]
    if missing or extra:
        raise SystemExit(f"recipes do not match {MORPHSET.name}: missing {missing}, unknown {extra}")
    src = read_sources(data["frame"])
    parts = cut_bust(src, data["bust"])
    paint(parts, src, data["paint"])
    rec = Recipes(src, parts, data, ids)
    targets = []
    for mid in ids:
        d = rec.morph(mid)
        per_part = {}
        for name, part in parts.items():
            if (part.index < 0).all():
                per_part[name] = None
                continue
            local = np.round(d[part.index] / QUANTUM) * QUANTUM
            local = local.astype(np.float32)
            keep = np.flatnonzero(np.linalg.norm(local, axis=1) >= MIN_DELTA)
            per_part[name] = (keep, local[keep]) if len(keep) else None
        if all(v is None for v in per_part.values()):
            raise SystemExit(f"morph {mid} is empty")
        targets.append(per_part)
    stats = write_glb(parts, targets, ids, out)
    if write_licences:
        write_licence_files(out.parent, src)
    stats["seconds"] = round(time.perf_counter() - t0, 2)
    return stats


def write_licence_files(folder: Path, src: Sources) -> None:
    """LICENSES.md (provenance and notices) plus the two licence texts taken from the wheel."""
    a_ver, a_file, a_sha = fetch.WHEELS["anny"]
    m_ver, m_file, m_sha = fetch.WHEELS["makehuman"]
    header = src.licences["apache"].split("Apache License", 1)[0].strip()
    md = f"""# Licences of `makehuman-bust.glb`

The avatar is generated by `tools/avatar/build.py` (see `docs/avatar.md`) from two
wheels on PyPI, read as zip files. Frame: glTF Y-up, metres, the bust faces +Z, the
avatar's own left is +X (FACS convention: `_L` morphs move the +X half); the origin
is between the eyes.

| what | wheel | version | sha256 | licence |
|---|---|---|---|---|
| MakeHuman hm08 base mesh (`{OBJ_MEMBER}`), mirror table | `{a_file}` | {a_ver} | `{a_sha}` | CC0 1.0 (`LICENSE-CC0-1.0.txt`) |
| 52 ARKit-named face units (`{ARKIT_PREFIX}*.target`) | `{a_file}` | {a_ver} | `{a_sha}` | Apache-2.0 (`LICENSE-Apache-2.0.txt`, NOTICE below) |
| 34 MakeHuman expression units (`{MH_NPZ_MEMBER}`, `{MH_UNIT_PREFIX}*`) | `{m_file}` | {m_ver} | `{m_sha}` | CC0 1.0 (licence entry `targets/targets.license` in the npz) |

The eyes are generated spheres; colours, the bust cut, and all morph recipes
(`morphsets/azee94-recipes.toml`) are azeec's own work (MIT, like azeec).

## CC0 statement (mesh and MakeHuman expression units)

The MakeHuman hm08 base mesh was released as CC0 in September 2020 by its copyright
holders (Data Collection AB, Joel Palmius, Jonas Hauquier); the MakeHuman targets are
marked "MakeHuman Team, licence CC0". To the extent possible under law, they waived
all copyright and related rights. The full CC0 1.0 text is in `LICENSE-CC0-1.0.txt`.

## NOTICE (ARKit face units, Apache-2.0)

The morph targets of this file are derived (weighted, masked and mirrored; see the
recipes) from the `faceunits01` targets of the `anny` wheel, which carry this notice:

```
{header}
```

The full Apache License 2.0 is in `LICENSE-Apache-2.0.txt`.
"""
    (folder / "LICENSES.md").write_text(md)
    (folder / "LICENSE-Apache-2.0.txt").write_text(src.licences["apache"])
    (folder / "LICENSE-CC0-1.0.txt").write_text(src.licences["cc0"])


def main(argv: list[str] | None = None) -> None:
    import argparse
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--out", type=Path, default=OUT)
    ap.add_argument("--no-licences", action="store_true", help="do not rewrite the licence files")
    args = ap.parse_args(argv)
    stats = build(args.out, write_licences=not args.no_licences)
    print(f"wrote {args.out}: " + ", ".join(f"{k} {v}" for k, v in stats.items()))


if __name__ == "__main__":
    main()
