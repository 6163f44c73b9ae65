"""Avatars: a glTF document and the morph targets azeec can drive in it."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .diagnostics import CompileError, error
from .resources import data

BUILTIN = "makehuman-bust.glb"


@dataclass(frozen=True)
class MorphTarget:
    """A node whose mesh has morph targets, and the targets' names in order."""
    node: int
    mesh: int
    names: tuple[str, ...]


@dataclass
class Avatar:
    document: object          # pygltflib.GLTF2
    blob: bytes               # the GLB binary chunk
    targets: tuple[MorphTarget, ...]
    source: str

    def target_names(self) -> set[str]:
        return {n for t in self.targets for n in t.names}


def builtin_avatar_bytes() -> bytes:
    return data("avatars").joinpath(BUILTIN).read_bytes()


def load_avatar(path: Path | None = None) -> Avatar:
    """The built-in bust, or a user's .glb."""
    import pygltflib

    if path is None:
        raw, source = builtin_avatar_bytes(), f"built-in {BUILTIN}"
    else:
        try:
            raw, source = Path(path).read_bytes(), str(path)
        except OSError as exc:
            raise CompileError(error("E301", f"cannot read avatar {path}: {exc.strerror}")) from None
    try:
        document = pygltflib.GLTF2.load_from_bytes(raw)
    except Exception as exc:  # pygltflib raises many kinds on bad input
        raise CompileError(error("E501", f"{source} is not a readable glTF binary: {exc}")) from None
    blob = document.binary_blob() or b""
    return Avatar(document, blob, _morph_targets(document), source)


def _morph_targets(document) -> tuple[MorphTarget, ...]:
    found = []
    for index, node in enumerate(document.nodes or []):
        if node.mesh is None:
            continue
        mesh = document.meshes[node.mesh]
        count = len(mesh.primitives[0].targets or []) if mesh.primitives else 0
        if not count:
            continue
        names = (mesh.extras or {}).get("targetNames") if isinstance(mesh.extras, dict) else None
        if not names or len(names) != count:
            names = [f"target_{i}" for i in range(count)]
        found.append(MorphTarget(index, node.mesh, tuple(str(n) for n in names)))
    return tuple(found)
