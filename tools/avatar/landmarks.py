"""Facial landmarks on the built-in avatar, and what they measure in millimetres.

Not part of azeec's pipeline: a development tool for calibrating the morphs (the build
uses it) and for telling rule apexes apart (tests use it).  The landmarks are named
MakeHuman vertices (`[landmark.*]` in morphsets/azee94-recipes.toml: brow, lids, mouth
corners, lips, nose wings, cheeks, chin); the build records where each one lives in the
glb (`mesh.extras.landmarks`), so a measurement reads the shipped file only.

    from tools.avatar.landmarks import Face
    face = Face.load()                       # avatars/makehuman-bust.glb
    face.measure({"AU1": 1.0, "AU4": 1.0})   # {"brow_inner_height_L": 6.1, ...} in mm
    face.vector({...})                       # the same, as an array in MEASURES order
    face.distance(a, b)                      # L2 between two weight sets' vectors, mm

`measure` applies morph weights by glTF's rule (base + sum of weight * target) and, with
`correctives=True` (the default), each corrective of morphsets/correctives.toml at the
product of its AUs' weights, as the scheduler is meant to drive them.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
GLB = ROOT / "avatars" / "makehuman-bust.glb"
CORRECTIVES = ROOT / "morphsets" / "correctives.toml"

# Every measure is a change from the neutral face, in mm; its sign says which way is "more".
MEASURES: dict[str, str] = {
    "brow_inner_height_L": "inner end of the left brow, up",
    "brow_inner_height_R": "inner end of the right brow, up",
    "brow_outer_height_L": "outer end of the left brow, up",
    "brow_outer_height_R": "outer end of the right brow, up",
    "brow_gap": "distance between the inner brow ends, wider",
    "lid_aperture_L": "left upper to lower lid margin, more open",
    "lid_aperture_R": "right upper to lower lid margin, more open",
    "lip_corner_height_L": "left mouth corner, up",
    "lip_corner_height_R": "right mouth corner, up",
    "lip_corner_width_L": "left mouth corner, outward",
    "lip_corner_width_R": "right mouth corner, outward",
    "mouth_opening": "gap between the lips at the midline, more open",
    "upper_lip_height": "upper lip at the midline, up",
    "lower_lip_height": "lower lip at the midline, up",
    "upper_lip_thickness": "upper vermilion, from its border to the lip line, thicker",
    "lower_lip_thickness": "lower vermilion, from the lip line to its border, thicker",
    "upper_lip_protrusion": "upper lip at the midline, forward",
    "lower_lip_protrusion": "lower lip at the midline, forward",
    "nose_wing_height_L": "left nose wing, up",
    "nose_wing_height_R": "right nose wing, up",
    "nose_width": "distance between the nose wings, wider",
    "cheek_height_L": "left cheek prominence, up",
    "cheek_height_R": "right cheek prominence, up",
    "cheek_bulge_L": "left cheek, out along its surface normal",
    "cheek_bulge_R": "right cheek, out along its surface normal",
    "cheek_puff_L": "left cheek beside the mouth, out along its surface normal",
    "cheek_puff_R": "right cheek beside the mouth, out along its surface normal",
    "chin_height": "chin point, up",
    "chin_protrusion": "chin point, forward",
    "chin_lateral": "chin point, toward the avatar's left (+X)",
    "tongue_protrusion": "tongue tip, forward",
    "tongue_height": "tongue tip, up",
}

# Landmark points each measure needs (bilateral ones as NAME_L / NAME_R).
POINTS = ("brow_inner", "brow_outer", "lid_upper", "lid_lower", "cheilion", "alare", "malar", "buccal")
MIDLINE = ("labrale_sup", "stomion_sup", "stomion_inf", "labrale_inf", "pogonion", "tongue_tip")


def point_names() -> list[str]:
    return [f"{p}_{s}" for p in POINTS for s in "LR"] + list(MIDLINE)


def measures(base: dict[str, np.ndarray], moved: dict[str, np.ndarray],
             normals: dict[str, np.ndarray]) -> dict[str, float]:
    """The MEASURES (mm) between two sets of landmark positions (metres); `normals` are the
    neutral surface normals at the landmarks (for the cheek bulge)."""
    def d(name, axis):
        return (moved[name][axis] - base[name][axis]) * 1e3

    def dist(a, b, pos, axis=None):
        v = pos[a] - pos[b]
        return v[axis] if axis is not None else float(np.linalg.norm(v))

    def change(a, b, axis=None):
        """Change of a's offset from b along an axis (signed: a lid passing the other closes
        past zero) or of their distance."""
        return (dist(a, b, moved, axis) - dist(a, b, base, axis)) * 1e3

    out = {}
    for s, sign in (("L", 1.0), ("R", -1.0)):
        out[f"brow_inner_height_{s}"] = d(f"brow_inner_{s}", 1)
        out[f"brow_outer_height_{s}"] = d(f"brow_outer_{s}", 1)
        out[f"lid_aperture_{s}"] = change(f"lid_upper_{s}", f"lid_lower_{s}", 1)
        out[f"lip_corner_height_{s}"] = d(f"cheilion_{s}", 1)
        out[f"lip_corner_width_{s}"] = sign * d(f"cheilion_{s}", 0)
        out[f"nose_wing_height_{s}"] = d(f"alare_{s}", 1)
        out[f"cheek_height_{s}"] = d(f"malar_{s}", 1)
        for point, measure in (("malar", "cheek_bulge"), ("buccal", "cheek_puff")):
            n = normals[f"{point}_{s}"] / np.linalg.norm(normals[f"{point}_{s}"])
            out[f"{measure}_{s}"] = float((moved[f"{point}_{s}"] - base[f"{point}_{s}"]) @ n) * 1e3
    out["brow_gap"] = change("brow_inner_L", "brow_inner_R", 0)
    out["nose_width"] = change("alare_L", "alare_R", 0)
    out["mouth_opening"] = d("stomion_sup", 1) - d("stomion_inf", 1)
    out["upper_lip_height"] = d("labrale_sup", 1)
    out["lower_lip_height"] = d("labrale_inf", 1)
    out["upper_lip_thickness"] = change("labrale_sup", "stomion_sup")
    out["lower_lip_thickness"] = change("labrale_inf", "stomion_inf")
    out["upper_lip_protrusion"] = d("labrale_sup", 2)
    out["lower_lip_protrusion"] = d("labrale_inf", 2)
    out["chin_height"] = d("pogonion", 1)
    out["chin_protrusion"] = d("pogonion", 2)
    out["chin_lateral"] = d("pogonion", 0)
    out["tongue_protrusion"] = d("tongue_tip", 2)
    out["tongue_height"] = d("tongue_tip", 1)
    return {k: float(out[k]) for k in MEASURES}


def resolve(data: dict, mirror: np.ndarray) -> dict[str, np.ndarray]:
    """MakeHuman vertex indices of every landmark point, from `[landmark.*]` (each a list of
    vertices averaged; `_R` points are the mirror images of the `_L` ones)."""
    out = {}
    for name in POINTS:
        left = np.array(data["landmark"][name]["vertices"], dtype=np.int64)
        out[f"{name}_L"] = left
        out[f"{name}_R"] = mirror[left]
    for name in MIDLINE:
        out[name] = np.array(data["landmark"][name]["vertices"], dtype=np.int64)
    return out


def load_correctives(path: Path = CORRECTIVES) -> dict[str, list[str]]:
    """Corrective name -> the AUs whose weights it multiplies, in file order."""
    if not path.exists():
        return {}
    with open(path, "rb") as f:
        return {name: list(c["aus"]) for name, c in tomllib.load(f)["corrective"].items()}


# ----------------------------------------------------------------------------- the glb

@dataclass
class Face:
    """The avatar's morph targets, read from the glb, and its landmarks."""
    names: list[str]
    base: np.ndarray          # (n, 3) all primitives stacked
    normals: np.ndarray       # (n, 3) neutral normals
    targets: np.ndarray       # (targets, n, 3)
    points: dict[str, np.ndarray]   # landmark -> stacked vertex indices
    correctives: dict[str, list[str]]

    @classmethod
    def load(cls, path: Path = GLB, correctives: Path = CORRECTIVES) -> "Face":
        from azeec.gltf import container

        doc = container.read_glb(Path(path).read_bytes(), str(path))

        def read(index: int) -> np.ndarray:
            return container.accessor_array(doc.gltf, doc.blob, index)

        (mesh,) = [m for m in doc.gltf["meshes"] if any(p.get("targets") for p in m["primitives"])]
        names = list(mesh["extras"]["targetNames"])
        bases, normals, offsets, deltas = [], [], [], []
        start = 0
        for p in mesh["primitives"]:
            pos = read(p["attributes"]["POSITION"])
            bases.append(pos)
            normals.append(read(p["attributes"]["NORMAL"]))
            offsets.append(start)
            start += len(pos)
            deltas.append([read(t["POSITION"]) for t in p["targets"]])
        targets = np.stack([np.vstack([d[k] for d in deltas]) for k in range(len(names))])
        points = {name: np.array([offsets[prim] + v for prim, v in where], dtype=np.int64)
                  for name, where in mesh["extras"]["landmarks"].items()}
        return cls(names, np.vstack(bases), np.vstack(normals), targets, points, load_correctives(correctives))

    def weights_vector(self, weights: dict[str, float], correctives: bool = True) -> np.ndarray:
        unknown = set(weights) - set(self.names)
        if unknown:
            raise KeyError(f"unknown morphs: {sorted(unknown)}")
        w = np.zeros(len(self.names))
        for name, value in weights.items():
            w[self.names.index(name)] = value
        if correctives:
            for name, aus in self.correctives.items():
                if name in self.names:
                    w[self.names.index(name)] = float(np.prod([weights.get(a, 0.0) for a in aus]))
        return w

    def positions(self, weights: dict[str, float], correctives: bool = True) -> np.ndarray:
        w = self.weights_vector(weights, correctives)
        return self.base + np.tensordot(w, self.targets, axes=1)

    def measure(self, weights: dict[str, float], correctives: bool = True) -> dict[str, float]:
        moved = self.positions(weights, correctives)
        at = {k: self.base[i].mean(0) for k, i in self.points.items()}
        now = {k: moved[i].mean(0) for k, i in self.points.items()}
        return measures(at, now, {k: self.normals[i].mean(0) for k, i in self.points.items()})

    def vector(self, weights: dict[str, float], correctives: bool = True) -> np.ndarray:
        m = self.measure(weights, correctives)
        return np.array([m[k] for k in MEASURES])

    def distance(self, a: dict[str, float], b: dict[str, float], correctives: bool = True) -> float:
        return float(np.linalg.norm(self.vector(a, correctives) - self.vector(b, correctives)))


def main(argv: list[str] | None = None) -> None:
    """`python -m tools.avatar.landmarks AU1=1 AU4=0.5`: the measures of that face, in mm."""
    import argparse

    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("weights", nargs="*", metavar="MORPH=WEIGHT")
    ap.add_argument("--glb", type=Path, default=GLB)
    ap.add_argument("--no-correctives", action="store_true", help="plain weighted sum of the morphs")
    args = ap.parse_args(argv)
    weights = {}
    for item in args.weights:
        name, _, value = item.partition("=")
        weights[name] = float(value or 1.0)
    face = Face.load(args.glb)
    for name, value in face.measure(weights, correctives=not args.no_correctives).items():
        print(f"{name:22s} {value:+7.2f} mm   {MEASURES[name]}")


if __name__ == "__main__":
    main()
