"""Avatars: a glTF document and the morph targets azeec can drive in it.

The document is kept as the JSON the file holds (a dict), not re-encoded through
pygltflib, so everything azeec does not know survives untouched: extensions,
extras, unknown properties, other animations, skins, textures.  Only the buffers
change: a .gltf's external or data-URI buffers and images are gathered into the
single binary chunk of the .glb azeec writes (the container's Document).  A user's
avatar is read whole under MAX_AVATAR_BYTES, the file and what it names together,
and checked (safety) before any of its numbers are trusted; the built-in bust, azeec's
own file, is not checked again at each start (2.9 ms of a one-sign compile).
"""
from __future__ import annotations

import os
from dataclasses import field
from pathlib import Path

from azeec.base import cache, limits
from azeec.base.diagnostics import CompileError
from azeec.base.diagnostics import codes as diag
from azeec.base.records import record, stored
from azeec.base.resources import data
from azeec.data.profiles import fold
from azeec.gltf import container, safety

BUILTIN = "makehuman-bust.glb"


@record(eq=False, repr=False)
class MorphTarget:
    """A node whose mesh has morph targets, and the targets' names in order."""
    node: int
    mesh: int
    names: tuple[str, ...]


@record(frozen=True, eq=False, repr=False)
class Avatar:
    """What the gltf stage hands export: the avatar's Document (as its two fields) and the
    morph targets and VRM expressions found in it."""
    gltf: dict                # the glTF JSON, buffers merged into buffer 0 (the GLB chunk)
    blob: bytes               # buffer 0's bytes
    targets: tuple[MorphTarget, ...]
    source: str
    # VRM 1.0 expressions: folded name -> [(node, target index, weight)]
    expressions: dict[str, list[tuple[int, int, float]]] = field(default_factory=dict)

    def target_names(self) -> set[str]:
        return {n for t in self.targets for n in t.names}


@stored(eq=False, repr=False)
class Bust:
    """What azeec's cache keeps of the built-in bust: its Avatar but the bytes, and where in
    the file the bytes are (the BIN chunk's offset and length)."""
    gltf: dict
    chunk: tuple[int, int] | None       # None: its buffer is not one span of the file, which is read whole
    targets: tuple[MorphTarget, ...]
    expressions: dict


def builtin_avatar_bytes() -> bytes:
    return data("avatars").joinpath(BUILTIN).read_bytes()


def load_avatar(path: Path | None = None) -> Avatar:
    """The built-in bust, or a user's .glb or .gltf."""
    if path is None:
        return builtin_avatar()
    return _avatar(limits.read_input(path, limits.MAX_AVATAR_BYTES, "avatar"), path)


def builtin_avatar() -> Avatar:
    """The built-in bust. Its JSON (113 KB), targets and expressions come from azeec's cache,
    keyed by the file's size and modification time (as azeec's own code is), and of the file
    only the BIN chunk is read: decoding the JSON and copying the chunk out of the whole
    file were 2.5 ms of a one-sign compile."""
    where, source = data("avatars").joinpath(BUILTIN), f"built-in {BUILTIN}"
    if not isinstance(where, Path):      # a zipped install: no file to read a part of
        return _avatar(where.read_bytes(), None)
    fd = os.open(where, os.O_RDONLY)
    try:
        info = os.fstat(fd)

        def build() -> Bust:     # read whole once, as a user's avatar is but for the safety checks
            raw = os.pread(fd, info.st_size, 0)
            whole, at = _read(raw, None)
            span = at if at is not None and whole.blob == container.chunk_at(raw, at) else None
            return Bust(whole.gltf, span, whole.targets, whole.expressions)
        bust = cache.cached("bust", [(BUILTIN, f"{info.st_size}\0{info.st_mtime_ns}")], build, Bust)
        blob = os.pread(fd, bust.chunk[1], bust.chunk[0]) if bust.chunk is not None else None
    finally:
        os.close(fd)
    if blob is None or len(blob) != bust.chunk[1]:   # changed since it was cached, under the same size and time
        return _avatar(builtin_avatar_bytes(), None)
    return Avatar(bust.gltf, blob, bust.targets, source, bust.expressions)


def _avatar(raw: bytes, path: Path | None) -> Avatar:
    """The Avatar in a file's bytes: a user's (path) checked before any of its numbers are
    trusted and its buffers gathered, or the built-in bust (None)."""
    return _read(raw, path)[0]


def _read(raw: bytes, path: Path | None) -> tuple[Avatar, tuple[int, int] | None]:
    """_avatar, and where in raw its BIN chunk is (offset, length; None for a .gltf)."""
    folder = None
    source = str(path) if path is not None else f"built-in {BUILTIN}"
    safety.raise_if(container.glb_problems(raw, source))
    gltf, at = container.split_at(raw, source)
    chunk = container.chunk_at(raw, at)
    if path is not None:   # safety is for what azeec did not write: the bust passes it (tests/test_startup.py)
        safety.raise_if(safety.check_schema(gltf, source))
        safety.raise_if(safety.check_uris(gltf, source) + safety.check_ranges(
            gltf, safety.declared_sizes(gltf, chunk), source))
    try:
        if path is not None and container.names_files(gltf):
            try:   # the folder, opened once: every buffer and image is opened from it, links refused
                folder = os.open(Path(path).resolve().parent, os.O_RDONLY | os.O_DIRECTORY)
            except OSError as exc:
                raise CompileError(diag.avatar_folder_unreadable(path=path, strerror=exc.strerror)) from None
        gltf, blob = container.gather_buffers(gltf, chunk, folder, source, limits.MAX_AVATAR_BYTES - len(raw))
    finally:
        if folder is not None:
            os.close(folder)
    if path is not None:
        safety.raise_if(safety.check_ranges(gltf, [len(blob)], source))
    return Avatar(gltf, blob, morph_targets(gltf), source, vrm_expressions(gltf)), at


def morph_targets(gltf: dict) -> tuple[MorphTarget, ...]:
    found = []
    meshes = gltf.get("meshes") or []
    for index, node in enumerate(gltf.get("nodes") or []):
        mesh_index = node.get("mesh")
        if mesh_index is None or not 0 <= mesh_index < len(meshes):
            continue
        mesh = meshes[mesh_index]
        primitives = mesh.get("primitives") or []
        count = len(primitives[0].get("targets") or []) if primitives else 0
        if not count:
            continue
        extras = mesh.get("extras")
        names = extras.get("targetNames") if isinstance(extras, dict) else None
        if not isinstance(names, list) or len(names) != count:
            names = [f"target_{i}" for i in range(count)]
        found.append(MorphTarget(index, mesh_index, tuple(str(n) for n in names)))
    return tuple(found)


def vrm_expressions(gltf: dict) -> dict[str, list[tuple[int, int, float]]]:
    """VRM 1.0 (VRMC_vrm) expressions and the morph targets each one moves."""
    vrm = (gltf.get("extensions") or {}).get("VRMC_vrm")
    if not isinstance(vrm, dict):
        return {}
    out: dict[str, list[tuple[int, int, float]]] = {}
    counts = {t.node: len(t.names) for t in morph_targets(gltf)}   # a bind names a target that exists
    groups = vrm.get("expressions") or {}
    for group in ("preset", "custom"):
        for name, expr in (groups.get(group) or {}).items():
            binds = []
            for b in (expr or {}).get("morphTargetBinds") or []:
                try:
                    bind = (int(b["node"]), int(b["index"]), float(b.get("weight", 1.0)))
                except (KeyError, TypeError, ValueError):
                    continue
                if 0 <= bind[1] < counts.get(bind[0], 0):
                    binds.append(bind)
            if binds:
                out.setdefault(fold(name), binds)
    return out
