"""The shipped avatar avatars/makehuman-bust.glb: structure, compactness and morph quality.

Reads the file with azeec's one glTF container (azeec/gltf/container.py, through
azeec.dev.inspect, as the other read-back tests do).  Face regions come from
morphsets/azee94-recipes.toml.  The rebuild test downloads the source wheels: run it
with AZEEC_AVATAR_BUILD_TEST=1.
"""
from __future__ import annotations

import os
import tomllib
from pathlib import Path

import numpy as np
import pytest

from azeec.dev.inspect import accessor_array, read_glb

ROOT = Path(__file__).resolve().parent.parent
GLB = ROOT / "avatars" / "makehuman-bust.glb"
MORPHS = tomllib.loads((ROOT / "morphsets" / "azee94.toml").read_text())["morph"]
RECIPES = tomllib.loads((ROOT / "morphsets" / "azee94-recipes.toml").read_text())
IDS = [m["id"] for m in MORPHS]
CORRECTIVES = tomllib.loads((ROOT / "morphsets" / "correctives.toml").read_text())["corrective"]
BY_ID = {m["id"]: m for m in MORPHS}
BAND = RECIPES["frame"]["midline_band"]

MM = 1e-3
# Regions a morph may also reach, beyond the one azee94.toml names (muscles act on neighbours).
NEIGHBOURS = {
    "brows": {"brows"},
    "lids": {"lids", "brows", "cheeks"},
    "cheeks": {"cheeks", "lids", "lips"},
    "nose": {"nose", "cheeks", "lips", "brows"},
    "lips": {"lips", "chin", "jaw", "cheeks"},
    "chin": {"chin", "lips", "jaw"},
    "jaw": {"jaw", "lips", "chin"},
    "tongue": {"tongue", "lips", "jaw"},
    "neck": {"neck", "jaw"},
}
# Regions a morph must not reach at all (beyond a trace).
FAR = {"brows": {"lips", "chin", "jaw", "tongue"}, "lids": {"lips", "chin", "tongue"},
       "nose": {"chin"}, "lips": {"brows"}, "jaw": {"brows"}, "chin": {"brows", "lids"},
       "tongue": {"brows", "lids"}, "cheeks": {"brows"}, "neck": {"brows", "lids"}}


def decode(gl, blob, index) -> np.ndarray:
    """An accessor as stored (integers stay integers, in float64), sparse values applied."""
    return accessor_array(gl, blob, index, stored=True)


def value(gl, blob, index) -> np.ndarray:
    """An accessor's values as a reader sees them: normalized integers mapped to [-1, 1] / [0, 1]."""
    return accessor_array(gl, blob, index)


class Avatar:
    def __init__(self, path: Path):
        self.gl, self.blob = read_glb(path.read_bytes())
        (self.mesh,) = [m for m in self.gl.meshes if any(p.targets for p in m.primitives)]
        prims = self.mesh.primitives
        self.base = np.vstack([value(self.gl, self.blob, p.attributes.POSITION) for p in prims])
        self.names = list(self.mesh.extras["targetNames"])
        self.all_deltas = np.stack([np.vstack([value(self.gl, self.blob, p.targets[k]["POSITION"]) for p in prims])
                                    for k in range(len(self.names))])              # (targets, n, 3)
        self.deltas = self.all_deltas[:len(IDS)]                                  # the 94 morphs
        self.part = np.concatenate([np.full(self.gl.accessors[p.attributes.POSITION].count, i)
                                    for i, p in enumerate(prims)])
        self.part_names = [self.gl.materials[p.material].name for p in prims]
        self.mirror = self._mirror_map()

    def _mirror_map(self) -> np.ndarray:
        """Index of each vertex's mirror image (x -> -x), by nearest neighbour within its part."""
        out = np.empty(len(self.base), dtype=np.int64)
        for part in np.unique(self.part):
            ids = np.flatnonzero(self.part == part)
            p = self.base[ids]
            r = p * [-1.0, 1.0, 1.0]
            for s in range(0, len(ids), 512):
                d = ((r[s:s + 512, None, :] - p[None, :, :]) ** 2).sum(-1)
                out[ids[s:s + 512]] = ids[d.argmin(1)]
        return out

    def delta(self, mid: str) -> np.ndarray:
        return self.deltas[IDS.index(mid)]


@pytest.fixture(scope="module")
def avatar() -> Avatar:
    return Avatar(GLB)


def in_region(p: np.ndarray, name: str) -> np.ndarray:
    r = RECIPES["region"][name]
    q = p.copy()
    if r.get("abs_x"):
        q[:, 0] = np.abs(q[:, 0])
    return (((q - np.array(r["centre"])) / np.array(r["radius"])) ** 2).sum(1) <= 1.0


def magnitude(d: np.ndarray) -> np.ndarray:
    return np.linalg.norm(d, axis=1)


# ----------------------------------------------------------------------------- file

def test_size_and_asset():
    assert GLB.stat().st_size <= 2 * 1024 * 1024
    gl, _ = read_glb(GLB.read_bytes())
    assert gl.asset.generator == "azeec avatar build"
    assert not gl.animations


def test_licence_notices_beside_the_file():
    text = (ROOT / "avatars" / "LICENSES.md").read_text()
    for needle in ("CC0", "Apache", "NAVER", "sha256", "anny-0.6.2", "makehuman-1.3.2", "+X"):
        assert needle in text
    assert (ROOT / "avatars" / "LICENSE-Apache-2.0.txt").exists()
    assert (ROOT / "avatars" / "LICENSE-CC0-1.0.txt").exists()


def test_one_mesh_one_node_94_targets_in_order(avatar):
    """The 94 morphs in morphset order, then the correctives in correctives.toml's order."""
    gl, mesh = avatar.gl, avatar.mesh
    assert mesh.extras["targetNames"] == IDS + list(CORRECTIVES)
    assert mesh.weights == [0.0] * (len(IDS) + len(CORRECTIVES))
    assert mesh.name == "azee-bust"
    users = [n for n in gl.nodes if n.mesh == gl.meshes.index(mesh)]
    assert len(users) == 1 and users[0].name == "azee-bust"
    assert len(mesh.primitives) >= 4
    for p in mesh.primitives:
        assert len(p.targets) == len(IDS) + len(CORRECTIVES)
    assert {"skin", "eyes", "teeth", "gums", "tongue"} <= set(avatar.part_names)


def test_targets_are_sparse_or_empty_with_exact_bounds(avatar):
    gl, blob = avatar.gl, avatar.blob
    for p in avatar.mesh.primitives:
        for t in p.targets:
            acc = gl.accessors[t["POSITION"]]
            assert acc.bufferView is None, "targets must be sparse (no dense bufferView)"
            dense = decode(gl, blob, t["POSITION"])
            if acc.sparse is None:
                assert acc.min == [0.0, 0.0, 0.0] and acc.max == [0.0, 0.0, 0.0]
                continue
            bv = gl.bufferViews[acc.sparse.indices.bufferView]
            idx = np.frombuffer(blob, np.uint16, acc.sparse.count, bv.byteOffset)
            assert (np.diff(idx.astype(np.int64)) > 0).all()
            assert acc.min == dense.min(0).tolist() and acc.max == dense.max(0).tolist()


def test_frame_y_up_metres_facing_plus_z(avatar):
    skin = avatar.base[avatar.part == avatar.part_names.index("skin")]
    height = skin[:, 1].max() - skin[:, 1].min()
    assert 0.25 < height < 0.5                      # a bust, in metres
    eyes = avatar.base[avatar.part == avatar.part_names.index("eyes")]
    assert eyes[:, 2].mean() > skin[:, 2].mean()    # the face looks along +Z
    assert abs(eyes[:, 1].mean()) < 0.01            # origin between the eyes


def test_validator_reports_no_errors_or_warnings():
    jsbridge = pytest.importorskip("jsbridge")
    (report,) = jsbridge.validate([GLB])
    assert report["numErrors"] == 0 and report["numWarnings"] == 0, report["messages"][:5]


def test_morph_deltas_are_quantised_shorts(avatar):
    """KHR_mesh_quantization: every morph target stores normalized signed shorts (31 um steps)."""
    gl = avatar.gl
    assert gl.extensionsUsed == gl.extensionsRequired == ["KHR_mesh_quantization"]
    kinds = {(gl.accessors[t["POSITION"]].componentType, gl.accessors[t["POSITION"]].normalized)
             for p in avatar.mesh.primitives for t in p.targets}
    assert kinds == {(5122, True)}
    assert gl.accessors[avatar.mesh.primitives[0].attributes.POSITION].componentType == 5126


def test_targets_carry_their_normal_change(avatar):
    """Each target's NORMAL deltas (normalized bytes on the POSITION's sparse indices) are the
    change of the smooth vertex normals the target causes, so viewers shade the morphed face."""
    from azeec.dev.render import load_model, vertex_normals
    gl, blob = avatar.gl, avatar.blob
    tris = [p.triangles for p in load_model(GLB).primitives]
    starts = np.concatenate([[0], np.cumsum(np.bincount(avatar.part))])
    checked = 0
    for p_index, p in enumerate(avatar.mesh.primitives):
        for k, t in enumerate(p.targets):
            pos, nrm = gl.accessors[t["POSITION"]], gl.accessors[t["NORMAL"]]
            assert (nrm.componentType, nrm.normalized) == (5120, True)
            assert (pos.sparse is None) == (nrm.sparse is None)
            if pos.sparse is not None:
                assert nrm.sparse.indices.bufferView == pos.sparse.indices.bufferView
                assert nrm.sparse.count == pos.sparse.count
    skin = slice(starts[0], starts[1])
    for mid in ("AU34", "AU12", "AU4"):
        k = avatar.names.index(mid)
        stored = value(gl, blob, avatar.mesh.primitives[0].targets[k]["NORMAL"])
        base = avatar.base[skin]
        moved = vertex_normals(base + avatar.all_deltas[k][skin], tris[0]) - vertex_normals(base, tris[0])
        on = np.abs(stored).sum(1) > 0
        assert on.sum() > 100
        assert np.abs(stored[on] - moved[on]).max() <= 0.6 / 127 + 1e-3
        checked += 1
    assert checked == 3


def probe(job: dict, tmp_path) -> dict:
    """Run tools/js/avatar_probe.mjs: the avatar posed and read back by three.js in Chromium."""
    import json
    import subprocess
    jsbridge = pytest.importorskip("jsbridge")
    node = jsbridge.require_node(True)
    path = tmp_path / "job.json"
    path.write_text(json.dumps({"file": str(GLB), **job}))
    proc = subprocess.run([node, "avatar_probe.mjs", str(path)], cwd=ROOT / "tools" / "js",
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def _local(avatar, flat: np.ndarray) -> list:
    starts = np.concatenate([[0], np.cumsum(np.bincount(avatar.part))])
    return [[int(p), (flat[avatar.part[flat] == p] - starts[p]).tolist()] for p in np.unique(avatar.part[flat])]


def test_three_js_reads_the_quantised_deltas(avatar, tmp_path):
    """three.js (the file's real consumer in CI) moves each vertex by what numpy decodes."""
    mids = ["AU1", "AU12_L", "AU26", "AU43", "tongue_out", "AU34"]
    picks, expected = [], []
    for mid in mids:
        d = avatar.delta(mid)
        top = np.argsort(-magnitude(d), kind="stable")[:60]
        flat = np.sort(top)
        picks.append(flat)
        expected.append(avatar.base[flat] + d[flat])
    steps = [{"weights": {mid: 1.0}, "positions": _local(avatar, flat)} for mid, flat in zip(mids, picks)]
    out = probe({"steps": steps}, tmp_path)
    assert len(out["steps"]) == len(mids)
    compared = 0
    for step, flat, want in zip(out["steps"], picks, expected):
        got = np.vstack([np.array(rows) for rows in step["positions"]])
        order = np.concatenate([flat[avatar.part[flat] == p] for p in np.unique(avatar.part[flat])])
        want = want[np.searchsorted(flat, order)]
        assert np.abs(got - want).max() < 2e-6
        compared += len(got)
    assert compared == 60 * len(mids)


# ----------------------------------------------------------------------------- morphs

@pytest.mark.parametrize("mid", IDS)
def test_morph_is_real_and_local(avatar, mid):
    d = avatar.delta(mid)
    m = magnitude(d)
    assert m.max() >= 0.5 * MM, f"{mid} barely moves ({m.max() * 1e3:.2f} mm)"
    region = BY_ID[mid]["region"]
    inside = np.zeros(len(m), bool)
    for name in NEIGHBOURS[region]:
        inside |= in_region(avatar.base, name)
    share = m[inside].sum() / m.sum()
    assert share >= 0.9, f"{mid}: only {share:.0%} of the motion is in {sorted(NEIGHBOURS[region])}"
    own = m[in_region(avatar.base, region)].sum() / m.sum()
    assert own >= 0.3, f"{mid}: only {own:.0%} of the motion is in its region {region}"
    far = np.zeros(len(m), bool)
    for name in FAR[region]:
        far |= in_region(avatar.base, name) & ~in_region(avatar.base, region)
    assert m[far].sum() / m.sum() <= 0.05, f"{mid} moves {sorted(FAR[region])}"


@pytest.mark.parametrize("mids,region", [
    (("AU1", "AU2", "AU4"), "brows"),
    (("AU5", "AU7", "AU43"), "lids"),
    (("AU9", "AU38", "AU39"), "nose"),
    (tuple(m["id"] for m in MORPHS if m.get("au") and 10 <= m["au"] <= 32 and m["region"] in ("lips", "jaw", "chin")),
     "lips+jaw"),
    (tuple(i for i in IDS if i.startswith("tongue_")), "tongue"),
])
def test_named_units_move_their_region(avatar, mids, region):
    names = ["lips", "jaw", "chin"] if region == "lips+jaw" else [region]
    inside = np.zeros(len(avatar.base), bool)
    for n in names:
        inside |= in_region(avatar.base, n)
    for mid in mids:
        m = magnitude(avatar.delta(mid))
        assert m[inside].sum() / m.sum() >= 0.5, mid
        assert inside[m.argmax()], f"{mid}: largest motion outside {region}"


def test_tongue_shapes_move_the_tongue(avatar):
    tongue = avatar.part == avatar.part_names.index("tongue")
    for mid in [i for i in IDS if i.startswith("tongue_")] + ["AU19", "AU36", "AU26_tongue_out"]:
        m = magnitude(avatar.delta(mid))
        assert m[tongue].max() >= 2 * MM, mid
    for mid in ("AU1", "AU12", "AU43"):
        assert magnitude(avatar.delta(mid))[tongue].max() == 0.0


def test_jaw_carries_lower_teeth_and_tongue(avatar):
    teeth = avatar.part == avatar.part_names.index("teeth")
    tongue = avatar.part == avatar.part_names.index("tongue")
    d = avatar.delta("AU26")
    assert d[teeth, 1].min() < -3 * MM and d[tongue, 1].min() < -3 * MM
    still = magnitude(d[teeth]) < 0.1 * MM
    assert 0.4 <= still.mean() <= 0.6               # the upper teeth stay with the skull


def test_targets_pairwise_distinct(avatar):
    flat = avatar.deltas.reshape(len(IDS), -1)
    for i in range(len(IDS)):
        diff = np.abs(flat[i + 1:] - flat[i]).max(1)
        for j, dd in enumerate(diff, start=i + 1):
            assert dd >= 0.3 * MM, f"{IDS[i]} and {IDS[j]} are (nearly) the same shape"


@pytest.mark.parametrize("mid", [m["id"] for m in MORPHS if "alt_of" in m])
def test_alternative_differs_visibly_from_base(avatar, mid):
    a, b = avatar.delta(mid), avatar.delta(BY_ID[mid]["alt_of"])
    diff = magnitude(a - b)
    assert diff.max() >= 1.5 * MM
    assert (diff >= 0.5 * MM).sum() >= 20, "the difference is a few vertices only"


# ----------------------------------------------------------------------------- sides

SIDED = [m["id"] for m in MORPHS if m["side"] == "L"]


@pytest.mark.parametrize("left", SIDED)
def test_pairs_mirror_each_other(avatar, left):
    right = left[:-2] + "_R"
    dl, dr = avatar.delta(left), avatar.delta(right)
    mirrored = dl[avatar.mirror] * [-1.0, 1.0, 1.0]
    assert np.abs(mirrored - dr).max() <= 2e-6, f"{right} is not the mirror image of {left}"


@pytest.mark.parametrize("left", [i for i in SIDED if not i.startswith("AU30")])
def test_left_moves_only_the_avatars_left(avatar, left):
    """FACS convention: `_L` is the avatar's own left, +X in the file."""
    x = avatar.base[:, 0]
    for mid, sign in ((left, 1.0), (left[:-2] + "_R", -1.0)):
        m = magnitude(avatar.delta(mid))
        assert m[sign * x < -BAND].max() == 0.0, f"{mid} moves the other half"
        assert m[sign * x > BAND].max() >= 0.5 * MM


@pytest.mark.parametrize("left", [i for i in SIDED if not i.startswith("AU30")])
def test_both_sides_sum_to_the_bilateral_morph(avatar, left):
    both = left[:-2]
    total = avatar.delta(left) + avatar.delta(both + "_R")
    assert np.abs(total - avatar.delta(both)).max() <= 0.1 * MM


def test_jaw_sideways_left_moves_to_plus_x(avatar):
    chin = in_region(avatar.base, "chin")
    assert avatar.delta("AU30_L")[chin, 0].mean() > 1 * MM
    assert avatar.delta("AU30_R")[chin, 0].mean() < -1 * MM


@pytest.mark.parametrize("mid", [m["id"] for m in MORPHS if m["side"] == "both"])
def test_bilateral_morphs_are_symmetric(avatar, mid):
    d = avatar.delta(mid)
    assert np.abs(d[avatar.mirror] * [-1.0, 1.0, 1.0] - d).max() <= 2e-6


# ----------------------------------------------------------------------------- build

def test_recipes_cover_the_morphset():
    assert set(RECIPES["morph"]) == set(IDS)
    assert list(RECIPES["corrective"]) == list(CORRECTIVES)


@pytest.mark.skipif(os.environ.get("AZEEC_AVATAR_BUILD_TEST") != "1",
                    reason="downloads the source wheels; set AZEEC_AVATAR_BUILD_TEST=1")
def test_build_is_reproducible(tmp_path):
    from tools.avatar import build

    a, b = tmp_path / "a.glb", tmp_path / "b.glb"
    build.build(a, write_licences=False)
    build.build(b, write_licences=False)
    assert a.read_bytes() == b.read_bytes()
    assert a.read_bytes() == GLB.read_bytes(), "the shipped avatar is stale: run `make avatar`"


# ----------------------------------------------------------------------------- landmarks

@pytest.fixture(scope="module")
def face():
    from tools.avatar.landmarks import Face
    return Face.load()


def test_landmarks_are_recorded_in_the_file(avatar):
    from tools.avatar.landmarks import point_names
    where = avatar.mesh.extras["landmarks"]
    assert sorted(where) == sorted(point_names())
    counts = np.bincount(avatar.part)
    for name, verts in where.items():
        part = avatar.part_names.index("tongue" if name.startswith("tongue") else "skin")
        assert verts and all(p == part and 0 <= v < counts[part] for p, v in verts), name


def test_measures_of_the_neutral_face_are_zero(face):
    from tools.avatar.landmarks import MEASURES
    m = face.measure({})
    assert list(m) == list(MEASURES) and len(m) == 32
    assert all(v == 0.0 for v in m.values())
    assert face.vector({}).shape == (32,)


def test_measures_follow_the_avatars_sides(face):
    """AU12_L lifts the avatar's left mouth corner (+X) only; AU12 lifts both alike."""
    left = face.measure({"AU12_L": 1.0})
    assert left["lip_corner_height_L"] > 5.0 and abs(left["lip_corner_height_R"]) < 0.05
    both = face.measure({"AU12": 1.0})
    for name in both:
        if name.endswith("_L"):
            assert both[name] == pytest.approx(both[name[:-2] + "_R"], abs=0.02), name
    assert face.measure({"AU30_L": 1.0})["chin_lateral"] > 5.0
    assert face.measure({"AU30_R": 1.0})["chin_lateral"] < -5.0


def test_measures_scale_linearly_and_distance_is_l2(face):
    a, b = {"AU4": 1.0, "AU7": 0.5}, {"AU4": 0.5, "AU7": 0.25}
    assert np.allclose(face.vector(a), 2 * face.vector(b), atol=1e-9)
    assert face.distance(a, a) == 0.0
    assert face.distance(a, {}) == pytest.approx(float(np.linalg.norm(face.vector(a))))
    with pytest.raises(KeyError):
        face.measure({"AU999": 1.0})


def test_calibrated_morphs_read_their_target(face):
    """Every `calibrate` entry of the recipes holds on the shipped (quantised) file."""
    checked = 0
    for mid, r in RECIPES["morph"].items():
        cal = r.get("calibrate")
        if not cal:
            continue
        m = face.measure({mid: 1.0}, correctives=False)
        names = [cal["measure"]] if isinstance(cal["measure"], str) else cal["measure"]
        got = m[names[0]] if len(names) == 1 else float(np.sqrt(sum(m[n] ** 2 for n in names)))
        assert got == pytest.approx(cal["mm"], abs=0.1), mid
        checked += 1
    assert checked >= 30


def _amplitude_table() -> list[tuple[str, list[str], float]]:
    text = (ROOT / "docs" / "avatar.md").read_text()
    section = text.split("## Amplitudes", 1)[1].split("\n## ", 1)[0]
    rows = []
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 6 or not cells[1].startswith("AU"):
            continue
        number = float(cells[3].split(" mm")[0].lstrip("+"))
        rows.append((cells[1], [c.strip() for c in cells[2].split(",")], number))
    return rows


def test_docs_amplitude_table_reports_the_file(face):
    rows = _amplitude_table()
    assert len(rows) >= 25
    for morphs, names, mm in rows:
        weights = {m: 1.0 for m in morphs.split("+")}
        m = face.measure(weights, correctives=False)
        got = m[names[0]] if len(names) == 1 else float(np.sqrt(sum(m[n] ** 2 for n in names)))
        assert got == pytest.approx(mm, abs=0.2), (morphs, names)


def test_brow_raise_and_smile_sit_in_the_published_range(face):
    """Weight 1 is an adult's maximum: brows up 6-13 mm, mouth corner 6.5-12 mm, jaw drop
    15-20 mm lip separation, mouth stretch within the maximal opening (44-51 mm)."""
    brows = face.measure({"AU1": 1.0, "AU2": 1.0})
    assert 6.0 <= brows["brow_inner_height_L"] <= 13.1 and 6.0 <= brows["brow_outer_height_L"] <= 13.1
    smile = face.measure({"AU12": 1.0})
    assert 6.45 <= float(np.hypot(smile["lip_corner_height_L"], smile["lip_corner_width_L"])) <= 12.11
    assert 15.0 <= face.measure({"AU26": 1.0})["mouth_opening"] <= 20.0
    assert 30.0 <= face.measure({"AU27": 1.0})["mouth_opening"] <= 51.3
    assert face.measure({"AU43": 1.0})["lid_aperture_L"] <= -8.5      # the lids meet


# ----------------------------------------------------------------------------- correctives

def test_correctives_are_declared_as_data():
    assert len(CORRECTIVES) >= 6
    for name, c in CORRECTIVES.items():
        assert name == "+".join(c["aus"]), name
        assert all(a in IDS and BY_ID[a]["side"] == "both" for a in c["aus"]), name
        assert len(c["note"]) > 80, name
    for need in ("AU1+AU4", "AU1+AU2+AU4", "AU6+AU12", "AU10+AU25", "AU18+AU24", "AU12+AU15"):
        assert need in CORRECTIVES


@pytest.mark.parametrize("name", list(CORRECTIVES))
def test_corrective_is_local_and_symmetric(avatar, name):
    d = avatar.all_deltas[avatar.names.index(name)]
    m = magnitude(d)
    assert m.max() >= 0.5 * MM, f"{name} does nothing"
    assert np.abs(d[avatar.mirror] * [-1.0, 1.0, 1.0] - d).max() <= 2e-6
    moved = np.zeros(len(m), bool)
    for au in CORRECTIVES[name]["aus"]:
        moved |= magnitude(avatar.delta(au)) > 0
    assert m[~moved].sum() <= 0.1 * m.sum(), f"{name} moves what none of its AUs moves"


def test_corrective_weight_is_the_product_of_its_aus(face):
    w = face.weights_vector({"AU1": 0.5, "AU4": 0.8, "AU2": 0.5})
    assert w[face.names.index("AU1+AU4")] == pytest.approx(0.4)
    assert w[face.names.index("AU1+AU2+AU4")] == pytest.approx(0.2)
    assert w[face.names.index("AU6+AU12")] == 0.0
    assert face.weights_vector({"AU1": 0.5, "AU4": 0.8}, correctives=False)[face.names.index("AU1+AU4")] == 0.0


def test_worry_brow_raises_the_inner_brows_and_draws_them_together(face):
    """FACS 1+4: the inner brows go up and together (the plain sum lowers the outer brows
    like a frown)."""
    plain = face.measure({"AU1": 1.0, "AU4": 1.0}, correctives=False)
    worry = face.measure({"AU1": 1.0, "AU4": 1.0})
    assert worry["brow_inner_height_L"] > 4.0 and worry["brow_inner_height_R"] > 4.0
    assert worry["brow_gap"] < -5.0
    assert worry["brow_inner_height_L"] > plain["brow_inner_height_L"]
    assert worry["brow_inner_height_L"] - worry["brow_outer_height_L"] > 5.0        # oblique
    assert worry["brow_outer_height_L"] > plain["brow_outer_height_L"] + 2.0      # not a frown
    half = face.measure({"AU1": 0.5, "AU4": 0.5})
    assert 0.0 < half["brow_inner_height_L"] < worry["brow_inner_height_L"] and half["brow_gap"] < 0.0


def test_fear_brow_is_raised_level_and_drawn_together(face):
    fear = face.measure({"AU1": 1.0, "AU2": 1.0, "AU4": 1.0})
    plain = face.measure({"AU1": 1.0, "AU2": 1.0, "AU4": 1.0}, correctives=False)
    assert fear["brow_inner_height_L"] > 5.0 and fear["brow_outer_height_L"] > 5.0
    assert abs(fear["brow_inner_height_L"] - fear["brow_outer_height_L"]) < 1.5
    assert fear["brow_gap"] < -5.0
    assert fear["brow_inner_height_L"] > plain["brow_inner_height_L"] + 1.5


def test_felt_smile_narrows_the_eyes_without_a_double_cheek_lift(face):
    felt = face.measure({"AU6": 1.0, "AU12": 1.0})
    plain = face.measure({"AU6": 1.0, "AU12": 1.0}, correctives=False)
    assert felt["lid_aperture_L"] < plain["lid_aperture_L"] - 1.0
    assert felt["cheek_height_L"] < plain["cheek_height_L"]
    assert felt["lip_corner_height_L"] == pytest.approx(plain["lip_corner_height_L"], abs=0.3)


def test_upper_lip_raise_with_lips_apart_lifts_and_everts_the_lip(face):
    both = face.measure({"AU10": 1.0, "AU25": 1.0})
    plain = face.measure({"AU10": 1.0, "AU25": 1.0}, correctives=False)
    assert both["upper_lip_height"] > plain["upper_lip_height"] + 1.0
    assert both["upper_lip_protrusion"] > plain["upper_lip_protrusion"] + 0.5
    assert both["mouth_opening"] > 8.0


def test_pursed_lips_are_narrow(face):
    """18+24: narrower than the pucker alone, not widened by the presser."""
    pursed = face.measure({"AU18": 1.0, "AU24": 1.0})
    pucker = face.measure({"AU18": 1.0})
    plain = face.measure({"AU18": 1.0, "AU24": 1.0}, correctives=False)
    for s in "LR":
        assert pursed[f"lip_corner_width_{s}"] < pucker[f"lip_corner_width_{s}"] < 0.0
        assert pursed[f"lip_corner_width_{s}"] < plain[f"lip_corner_width_{s}"] - 1.0
    assert pursed["mouth_opening"] < 0.0


def test_smile_against_depressor_pulls_the_corners_out_flat(face):
    both = face.measure({"AU12": 1.0, "AU15": 1.0})
    plain = face.measure({"AU12": 1.0, "AU15": 1.0}, correctives=False)
    assert abs(both["lip_corner_height_L"]) < 1.5 < plain["lip_corner_height_L"]
    assert both["lip_corner_width_L"] > plain["lip_corner_width_L"] + 1.0


# ----------------------------------------------------------------------------- skeleton

JOINT_NAMES = ["root", "neck01", "neck02", "neck03", "head", "eye.L", "eye.R"]


def _quat(axis, degrees: float) -> list[float]:
    a = np.radians(degrees) / 2
    return [*(np.asarray(axis, float) * np.sin(a)), float(np.cos(a))]


def _rotation(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


class Skin:
    """The file's skin, read independently of any viewer, and linear blend skinning in numpy."""

    def __init__(self, avatar: Avatar):
        gl, blob = avatar.gl, avatar.blob
        (skin,) = gl.skins
        self.nodes = skin.joints
        self.names = [gl.nodes[j].name for j in skin.joints]
        self.ibm = value(gl, blob, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
        parent = {c: i for i, n in enumerate(gl.nodes) for c in (n.children or [])}
        self.parent = [self.nodes.index(parent[j]) if j in parent else -1 for j in self.nodes]
        self.local = [np.array(gl.nodes[j].translation or [0, 0, 0], float) for j in self.nodes]
        prims = avatar.mesh.primitives
        self.joints = np.vstack([decode(gl, blob, p.attributes.JOINTS_0) for p in prims]).astype(np.int64)
        self.weights = np.vstack([value(gl, blob, p.attributes.WEIGHTS_0) for p in prims])
        self.raw_weights = np.vstack([decode(gl, blob, p.attributes.WEIGHTS_0) for p in prims]).astype(np.int64)

    def world(self, rotations: dict) -> list[np.ndarray]:
        out = []
        for j, name in enumerate(self.names):
            m = np.eye(4)
            m[:3, :3] = _rotation(rotations[name]) if name in rotations else np.eye(3)
            m[:3, 3] = self.local[j]
            out.append(m if self.parent[j] < 0 else out[self.parent[j]] @ m)
        return out

    def pose(self, points: np.ndarray, rows: np.ndarray, rotations: dict) -> np.ndarray:
        mats = [w @ i for w, i in zip(self.world(rotations), self.ibm)]
        hom = np.c_[points, np.ones(len(points))]
        out = np.zeros((len(points), 3))
        for k in range(4):
            m = np.stack([mats[j] for j in self.joints[rows, k]])
            out += self.weights[rows, k, None] * np.einsum("nij,nj->ni", m, hom)[:, :3]
        return out

    def fraction(self, names) -> np.ndarray:
        """Per vertex, the weight that follows any of the named joints."""
        ids = [self.names.index(n) for n in names]
        return sum(np.where(np.isin(self.joints[:, k], ids), self.weights[:, k], 0.0) for k in range(4))


@pytest.fixture(scope="module")
def skin(avatar):
    return Skin(avatar)


def test_skeleton_joints_from_the_makehuman_rig(avatar, skin):
    gl = avatar.gl
    assert skin.names == JOINT_NAMES
    assert skin.parent == [-1, 0, 1, 2, 3, 4, 4]
    users = [n for n in gl.nodes if n.mesh is not None]
    assert len(users) == 1 and users[0].skin == 0 and users[0].name == "azee-bust"
    assert not any((users[0].translation, users[0].rotation, users[0].scale, users[0].matrix))
    assert gl.skins[0].skeleton == skin.nodes[0]
    heads = np.array([w[:3, 3] for w in skin.world({})])
    for j, h in enumerate(heads):        # inverse bind matrices undo the rest pose exactly
        assert np.allclose(skin.ibm[j] @ np.r_[h, 1.0], [0, 0, 0, 1], atol=1e-6)
    eyes = avatar.base[avatar.part == avatar.part_names.index("eyes")]
    for name, sign in (("eye.L", 1.0), ("eye.R", -1.0)):
        ball = eyes[np.sign(eyes[:, 0]) == sign]
        assert np.linalg.norm(heads[JOINT_NAMES.index(name)] - 0.5 * (ball.min(0) + ball.max(0))) < 2e-4
    y = heads[:5, 1]
    assert (np.diff(y) > 0).all() and heads[0, 1] < -0.15 and abs(heads[4, 1] + 0.03) < 0.02   # chest to skull base


def test_skin_weights_sum_to_one_and_eyes_ride_the_eye_joints(avatar, skin):
    assert (skin.raw_weights.sum(1) == 255).all()
    eyes = avatar.part == avatar.part_names.index("eyes")
    x = avatar.base[:, 0]
    assert (skin.fraction(["eye.L"])[eyes & (x > 0)] == 1.0).all()
    assert (skin.fraction(["eye.R"])[eyes & (x < 0)] == 1.0).all()
    assert (skin.fraction(["eye.L", "eye.R"])[~eyes] == 0.0).all()       # lids stay on the head
    for part in ("teeth", "gums", "tongue"):
        assert (skin.fraction(["head"])[avatar.part == avatar.part_names.index(part)] == 1.0).all()
    shoulders = (avatar.base[:, 1] < -0.2) & (np.abs(avatar.base[:, 0]) > 0.06)
    assert shoulders.sum() > 100 and (skin.fraction(["root"])[shoulders] > 0.95).all()


def test_head_weight_fades_smoothly_down_the_neck(avatar, skin):
    """No crease: across any skin edge the share that follows `head` changes by < 5% per mm."""
    from azeec.dev.render import load_model
    tris = load_model(GLB).primitives[avatar.part_names.index("skin")].triangles
    e = np.unique(np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), 1), axis=0)
    f = skin.fraction(["head", "eye.L", "eye.R"])
    length = np.linalg.norm(avatar.base[e[:, 0]] - avatar.base[e[:, 1]], axis=1) * 1e3
    jump = np.abs(f[e[:, 0]] - f[e[:, 1]])
    assert (jump / length).max() < 0.05 and jump.max() < 0.35
    neck = (avatar.part == 0) & (avatar.base[:, 1] < -0.1) & (avatar.base[:, 1] > -0.2)
    assert 0.05 < f[neck].mean() < 0.8                              # the neck shares the turn


def _landmark(avatar, name) -> int:
    (p, v), = avatar.mesh.extras["landmarks"][name][:1]
    return int(np.flatnonzero(avatar.part == p)[v])


def test_head_turn_in_three_js(avatar, skin, tmp_path):
    """three.js turns `head` 20 degrees: the nose tip swings about the head joint, the
    shoulders stay, the eyeballs and lids keep their places relative to each other."""
    skin_part = avatar.part == avatar.part_names.index("skin")
    x, y, z = avatar.base.T
    nose = int(np.argmax(np.where(skin_part & (np.abs(x) < 1e-3), z, -1.0)))
    shoulders = np.flatnonzero(skin_part & (y < -0.2) & (np.abs(x) > 0.06))[::20]
    eyes = np.flatnonzero(avatar.part == avatar.part_names.index("eyes"))[::25]
    lids = np.array([_landmark(avatar, n) for n in ("lid_upper_L", "lid_lower_L", "lid_upper_R", "lid_lower_R")])
    rows = np.unique(np.r_[nose, shoulders, eyes, lids])
    yaw = _quat([0, 1, 0], 20.0)
    turned = {"head": yaw}
    gaze = {"eye.L": _quat([0, 1, 0], 20.0), "eye.R": _quat([0, 1, 0], 20.0)}
    out = probe({"steps": [{"positions": _local(avatar, rows)},
                           {"rotations": turned, "positions": _local(avatar, rows)},
                           {"rotations": gaze, "positions": _local(avatar, rows)}]}, tmp_path)
    order = np.concatenate([rows[avatar.part[rows] == p] for p in np.unique(avatar.part[rows])])
    rest, head, eyes_turned = (dict(zip(order.tolist(), np.vstack([np.array(r) for r in s["positions"]])))
                               for s in out["steps"])
    assert len(rest) == len(rows) >= 40
    for r in rows:            # three.js agrees with the file's skin, posed in numpy
        assert np.abs(rest[r] - avatar.base[r]).max() < 1e-6
        assert np.abs(head[r] - skin.pose(avatar.base[[r]], np.array([r]), turned)[0]).max() < 1e-5
    h = np.array(skin.world({})[JOINT_NAMES.index("head")][:3, 3])
    want = h + _rotation(yaw) @ (avatar.base[nose] - h)
    assert np.linalg.norm(head[nose] - want) < 1e-4
    swing = np.linalg.norm(head[nose] - avatar.base[nose])
    assert 0.045 < swing < 0.06                                  # 2 sin(10 deg) x the 15 cm to the joint
    assert head[nose][0] > avatar.base[nose][0] + 0.02           # toward the avatar's left
    assert max(np.linalg.norm(head[r] - avatar.base[r]) for r in shoulders) < 1e-4
    for e in eyes:
        for lid in lids:
            assert abs(np.linalg.norm(head[e] - head[lid]) - np.linalg.norm(avatar.base[e] - avatar.base[lid])) < 2e-5
    centre = {s: np.array(skin.world({})[JOINT_NAMES.index(n)][:3, 3]) for s, n in ((1, "eye.L"), (-1, "eye.R"))}
    for e in eyes:           # the eyes turn in place; the lids do not move
        c = centre[1 if avatar.base[e, 0] > 0 else -1]
        assert abs(np.linalg.norm(eyes_turned[e] - c) - np.linalg.norm(avatar.base[e] - c)) < 1e-5
    for lid in lids:
        assert np.linalg.norm(eyes_turned[lid] - avatar.base[lid]) < 1e-6       # float32 skinning
    pole = [e for e in eyes if avatar.base[e, 0] > 0 and np.dot(avatar.base[e] - centre[1], [0, 0, 1]) > 0.014]
    for e in pole:
        a, b = avatar.base[e] - centre[1], eyes_turned[e] - centre[1]
        assert abs(np.degrees(np.arccos(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b))) - 20.0) < 1.0
