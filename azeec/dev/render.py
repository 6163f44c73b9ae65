"""Small headless renderer for azeec glb files (moderngl with EGL, no display needed).

The file is read by the glTF container; morph targets and linear blend skinning (a glTF
skin posed by per-joint rotations) are applied on the CPU with numpy, normals are
recomputed after posing, and the face is lit by a key and a fill light with vertex
colours times the material base colour.  Used by `tools/avatar/sheet.py` and
`tools/sheet.py` for the contact sheets.  moderngl and PIL are the optional `render`
extra: they are imported where the drawing is, so the posing runs without them.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from azeec.gltf import container

@dataclass
class Primitive:
    positions: np.ndarray            # (n, 3) float32
    triangles: np.ndarray            # (m, 3) int
    colours: np.ndarray              # (n, 3) linear RGB
    targets: list[np.ndarray] = field(default_factory=list)   # one (n, 3) delta per morph
    joints: np.ndarray | None = None    # (n, 4) indices into the skin's joints (JOINTS_0)
    weights: np.ndarray | None = None   # (n, 4) skin weights (WEIGHTS_0)


def quaternion_matrix(q) -> np.ndarray:
    """3x3 rotation of a unit quaternion stored (x, y, z, w), as glTF stores it."""
    x, y, z, w = np.asarray(q, np.float64) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@dataclass
class Node:
    name: str
    parent: int | None
    translation: np.ndarray          # (3,)
    rotation: np.ndarray             # (4,) x, y, z, w
    scale: np.ndarray                # (3,)
    matrix: np.ndarray | None = None  # a node given by matrix keeps it (no rotation override)

    def local(self, rotation=None) -> np.ndarray:
        if self.matrix is not None and rotation is None:
            return self.matrix
        m = np.eye(4)
        m[:3, :3] = quaternion_matrix(self.rotation if rotation is None else rotation) * self.scale
        m[:3, 3] = self.translation
        return m


@dataclass
class Skin:
    """The node hierarchy at rest and the skin's joints, enough to pose the mesh."""
    nodes: list[Node]
    joints: list[int]                # node index per skin joint
    inverse_bind: np.ndarray         # (j, 4, 4)

    def joint_matrices(self, rotations: dict[str, object] | None = None) -> np.ndarray:
        """(j, 4, 4) jointWorld @ inverseBind, each named node turned to its given local
        rotation (the node's whole local rotation), the others at rest."""
        rotations = rotations or {}
        names = {n.name for n in self.nodes}
        unknown = set(rotations) - names
        if unknown:
            raise KeyError(f"unknown joint nodes: {sorted(unknown)}")
        world: dict[int, np.ndarray] = {}

        def of(i: int) -> np.ndarray:
            if i not in world:
                node = self.nodes[i]
                local = node.local(rotations.get(node.name))
                world[i] = local if node.parent is None else of(node.parent) @ local
            return world[i]

        return np.stack([of(j) for j in self.joints]) @ self.inverse_bind


def skin_positions(pos: np.ndarray, joints: np.ndarray, weights: np.ndarray, matrices: np.ndarray) -> np.ndarray:
    """Linear blend skinning: each vertex by the weighted sum of its joints' matrices."""
    blend = np.einsum("nk,nkij->nij", weights.astype(np.float64), matrices[joints.astype(np.int64)])
    return np.einsum("nij,nj->ni", blend[:, :3, :3], pos) + blend[:, :3, 3]


@dataclass
class Model:
    """The first mesh of a glb that has morph targets (else the first mesh)."""
    primitives: list[Primitive]
    target_names: list[str]
    skin: Skin | None = None

    def posed(self, weights: dict[str, float] | None = None,
              rotations: dict[str, object] | None = None) -> list[np.ndarray]:
        """Morphed positions, then skinned by the joints' local `rotations` (quaternions by
        node name) where the mesh has a skin; without a skin or rotations, the morphed mesh."""
        out = self.morphed(weights)
        if self.skin is None or not rotations:
            return out
        matrices = self.skin.joint_matrices(rotations)
        return [pos if p.joints is None else skin_positions(pos, p.joints, p.weights, matrices)
                for p, pos in zip(self.primitives, out)]

    def morphed(self, weights: dict[str, float] | None = None) -> list[np.ndarray]:
        weights = weights or {}
        unknown = set(weights) - set(self.target_names)
        if unknown:
            raise KeyError(f"unknown morph targets: {sorted(unknown)}")
        active = [(self.target_names.index(k), float(w)) for k, w in weights.items() if w]
        out = []
        for p in self.primitives:
            pos = p.positions.astype(np.float64)
            for k, w in active:
                pos = pos + w * p.targets[k]
            out.append(pos)
        return out


def load_model(glb_path: str | Path) -> Model:
    doc = container.read_glb(Path(glb_path).read_bytes(), str(glb_path))
    gltf = doc.gltf

    def read(index: int) -> np.ndarray:
        return container.accessor_array(gltf, doc.blob, index)

    meshes = gltf.get("meshes") or []
    mesh = next((m for m in meshes if any(p.get("targets") for p in m["primitives"])), meshes[0])
    skin = _skin(gltf, read, meshes.index(mesh))
    materials = gltf.get("materials") or []
    prims = []
    for p in mesh["primitives"]:
        attributes = p["attributes"]
        pos = read(attributes["POSITION"]).astype(np.float32)
        if p.get("indices") is not None:
            tris = read(p["indices"]).reshape(-1, 3).astype(np.int64)
        else:
            tris = np.arange(len(pos)).reshape(-1, 3)
        base = [1.0, 1.0, 1.0]
        if p.get("material") is not None and materials[p["material"]].get("pbrMetallicRoughness"):
            base = (materials[p["material"]]["pbrMetallicRoughness"].get("baseColorFactor") or base)[:3]
        if "COLOR_0" in attributes:
            col = read(attributes["COLOR_0"])[:, :3].astype(np.float32)
        else:
            col = np.ones((len(pos), 3), np.float32)
        targets = [read(t["POSITION"]).astype(np.float32) for t in p.get("targets") or []]
        joints = weights = None
        if skin is not None and "JOINTS_0" in attributes and "WEIGHTS_0" in attributes:
            joints = read(attributes["JOINTS_0"]).astype(np.int64)
            weights = read(attributes["WEIGHTS_0"]).astype(np.float32).astype(np.float64)  # as a float32 GPU has them
        prims.append(Primitive(pos, tris, col * np.array(base, np.float32), targets, joints, weights))
    names = list((mesh.get("extras") or {}).get("targetNames", []))
    return Model(prims, names, skin)


def _skin(gltf: dict, read, mesh: int) -> Skin | None:
    """The skin of the first node that draws `mesh` with one, with the file's rest nodes."""
    all_nodes = gltf.get("nodes") or []
    owner = next((n for n in all_nodes if n.get("mesh") == mesh and n.get("skin") is not None), None)
    if owner is None:
        return None
    gskin = gltf["skins"][owner["skin"]]
    parents = {c: i for i, n in enumerate(all_nodes) for c in n.get("children") or []}
    nodes = [Node(n.get("name") or f"node{i}", parents.get(i),
                  np.array(n.get("translation") or [0.0, 0.0, 0.0], np.float64),
                  np.array(n.get("rotation") or [0.0, 0.0, 0.0, 1.0], np.float64),
                  np.array(n.get("scale") or [1.0, 1.0, 1.0], np.float64),
                  np.array(n["matrix"], np.float64).reshape(4, 4).T if n.get("matrix") else None)
             for i, n in enumerate(all_nodes)]
    if gskin.get("inverseBindMatrices") is not None:
        ibm = read(gskin["inverseBindMatrices"]).reshape(-1, 4, 4)
        ibm = np.transpose(ibm, (0, 2, 1))      # glTF matrices are column-major
    else:
        ibm = np.tile(np.eye(4), (len(gskin["joints"]), 1, 1))
    return Skin(nodes, list(gskin["joints"]), ibm)


def vertex_normals(pos: np.ndarray, tris: np.ndarray) -> np.ndarray:
    fn = np.cross(pos[tris[:, 1]] - pos[tris[:, 0]], pos[tris[:, 2]] - pos[tris[:, 0]])
    n = np.zeros_like(pos)
    for k in range(3):
        np.add.at(n, tris[:, k], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def _look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    eye, target, up = (np.asarray(a, np.float64) for a in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def _perspective(fov_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    f = 1.0 / np.tan(np.radians(fov_deg) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


_VERT = """
#version 330
uniform mat4 mvp;
in vec3 in_pos; in vec3 in_nrm; in vec3 in_col;
out vec3 v_nrm; out vec3 v_col; out vec3 v_pos;
void main() { gl_Position = mvp * vec4(in_pos, 1.0); v_nrm = in_nrm; v_col = in_col; v_pos = in_pos; }
"""
_FRAG = """
#version 330
uniform vec3 eye;
in vec3 v_nrm; in vec3 v_col; in vec3 v_pos;
out vec4 colour;
void main() {
    vec3 n = normalize(v_nrm);
    vec3 v = normalize(eye - v_pos);
    if (dot(n, v) < 0.0) n = -n;
    vec3 key = normalize(vec3(-0.45, 0.6, 0.8));
    vec3 fill = normalize(vec3(0.6, 0.1, 0.7));
    float d = 0.85 * max(dot(n, key), 0.0) + 0.35 * max(dot(n, fill), 0.0);
    float s = 0.12 * pow(max(dot(n, normalize(key + v)), 0.0), 24.0);
    vec3 c = v_col * (0.22 + d) + vec3(s);
    colour = vec4(pow(clamp(c, 0.0, 1.0), vec3(1.0 / 2.2)), 1.0);
}
"""

_CTX = {}


def _context():
    import moderngl   # optional: the `render` extra

    if "ctx" not in _CTX:
        ctx = moderngl.create_context(standalone=True, backend="egl")
        _CTX["ctx"] = ctx
        _CTX["prog"] = ctx.program(vertex_shader=_VERT, fragment_shader=_FRAG)
    return _CTX["ctx"], _CTX["prog"]


# Close-up on the built-in bust's face (origin between the eyes, metres).
FACE_VIEW = {"target": (0.0, -0.035, 0.02), "distance": 0.42, "yaw": 0.0, "pitch": 0.0, "fov": 28.0}


def render_face(model, weights: dict[str, float] | None = None, size: tuple[int, int] = (320, 400),
                view: dict | None = None, background=(0.93, 0.93, 0.95), supersample: int = 2,
                rotations: dict[str, object] | None = None):
    """Render `model` (a Model or a glb path) with morph `weights` and joint `rotations`
    (local quaternions by node name, for a skinned mesh) to a PIL image."""
    from PIL import Image   # optional: the `render` extra

    if not isinstance(model, Model):
        model = load_model(model)
    v = {**FACE_VIEW, **(view or {})}
    ctx, prog = _context()
    w, h = size[0] * supersample, size[1] * supersample
    data, offset, faces = [], 0, []
    for p, pos in zip(model.primitives, model.posed(weights, rotations)):
        nrm = vertex_normals(pos, p.triangles)
        data.append(np.hstack([pos, nrm, p.colours]).astype(np.float32))
        faces.append(p.triangles + offset)
        offset += len(pos)
    vbo = ctx.buffer(np.vstack(data).tobytes())
    ibo = ctx.buffer(np.vstack(faces).astype(np.uint32).tobytes())
    vao = ctx.vertex_array(prog, [(vbo, "3f 3f 3f", "in_pos", "in_nrm", "in_col")], ibo)
    fbo = ctx.simple_framebuffer((w, h))
    fbo.use()
    ctx.enable(ctx.DEPTH_TEST)
    fbo.clear(*background, 1.0)
    yaw, pitch = np.radians(v["yaw"]), np.radians(v["pitch"])
    target = np.array(v["target"], np.float64)
    eye = target + v["distance"] * np.array([np.sin(yaw) * np.cos(pitch), np.sin(pitch), np.cos(yaw) * np.cos(pitch)])
    mvp = _perspective(v["fov"], w / h, 0.01, 10.0) @ _look_at(eye, target)
    prog["mvp"].write(mvp.T.astype(np.float32).tobytes())
    prog["eye"].value = tuple(eye)
    vao.render()
    img = Image.frombytes("RGB", (w, h), fbo.read(components=3)).transpose(Image.Transpose.FLIP_TOP_BOTTOM)
    for obj in (vao, vbo, ibo, fbo):
        obj.release()
    if supersample > 1:
        img = img.resize(size, Image.Resampling.LANCZOS)
    return img


def contact_sheet(tiles, columns: int = 4, label_height: int = 34, background=(255, 255, 255)):
    """Grid of (label, image) tiles; a label may hold two lines separated by a newline."""
    from PIL import Image, ImageDraw, ImageFont   # optional: the `render` extra

    tw = max(im.width for _, im in tiles)
    th = max(im.height for _, im in tiles)
    rows = (len(tiles) + columns - 1) // columns
    sheet = Image.new("RGB", (columns * tw, rows * (th + label_height)), background)
    draw = ImageDraw.Draw(sheet)
    try:
        font = ImageFont.load_default(size=13)
    except TypeError:  # Pillow < 10.1
        font = ImageFont.load_default()
    for i, (label, im) in enumerate(tiles):
        x, y = (i % columns) * tw, (i // columns) * (th + label_height)
        sheet.paste(im, (x, y + label_height))
        draw.multiline_text((x + 6, y + 3), label, fill=(0, 0, 0), font=font, spacing=2)
    return sheet
