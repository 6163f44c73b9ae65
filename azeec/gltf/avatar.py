"""Avatars: a glTF document and the morph targets azeec can drive in it.

The document is kept as the JSON the file holds (a dict), not re-encoded through
pygltflib, so everything azeec does not know survives untouched: extensions,
extras, unknown properties, other animations, skins, textures.  Only the buffers
change: a .gltf's external or data-URI buffers and images are gathered into the
single binary chunk of the .glb azeec writes.  External URIs must be relative
paths inside the avatar's own folder; absolute paths, schemes and `..` that
escape the folder are refused (E502).
"""
from __future__ import annotations

import base64
import json
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote

from azeec.base.diagnostics import CompileError, error
from azeec.base.resources import data

BUILTIN = "makehuman-bust.glb"
GLB_MAGIC, JSON_CHUNK, BIN_CHUNK = b"glTF", 0x4E4F534A, 0x004E4942
ALIGN = 16
MIME = {b"\x89PNG": "image/png", b"\xff\xd8\xff": "image/jpeg", b"\xabKTX": "image/ktx2"}
MIME_BY_SUFFIX = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".webp": "image/webp",
                  ".ktx2": "image/ktx2"}


@dataclass(frozen=True)
class MorphTarget:
    """A node whose mesh has morph targets, and the targets' names in order."""
    node: int
    mesh: int
    names: tuple[str, ...]


@dataclass
class Avatar:
    gltf: dict                # the glTF JSON, buffers merged into buffer 0 (the GLB chunk)
    blob: bytes               # the GLB binary chunk
    targets: tuple[MorphTarget, ...]
    source: str
    # VRM 1.0 expressions: folded name -> [(node, target index, weight)]
    expressions: dict[str, list[tuple[int, int, float]]] = field(default_factory=dict)

    def target_names(self) -> set[str]:
        return {n for t in self.targets for n in t.names}


def builtin_avatar_bytes() -> bytes:
    return data("avatars").joinpath(BUILTIN).read_bytes()


def load_avatar(path: Path | None = None) -> Avatar:
    """The built-in bust, or a user's .glb or .gltf."""
    import os

    from azeec.base.limits import MAX_AVATAR_BYTES, read_input

    folder = None
    if path is None:
        raw, source = builtin_avatar_bytes(), f"built-in {BUILTIN}"
    else:
        raw, source = read_input(path, MAX_AVATAR_BYTES, "avatar"), str(path)
    from azeec.gltf import safety
    safety.raise_if(safety.check_container(raw, source))
    gltf, chunk = parse_container(raw, source)
    safety.raise_if(safety.check_schema(gltf, source))
    safety.raise_if(safety.check_uris(gltf, source) + safety.check_ranges(gltf, safety.declared_sizes(gltf, chunk),
                                                                         source))
    try:
        if path is not None and _names_files(gltf):
            try:   # the folder, opened once: every buffer and image is opened from it, links refused
                folder = os.open(Path(path).resolve().parent, os.O_RDONLY | os.O_DIRECTORY)
            except OSError as exc:
                raise CompileError(error("E301", f"cannot open the folder of avatar {path}: {exc.strerror}")) from None
        gltf, blob = gather_buffers(gltf, chunk, folder, source, MAX_AVATAR_BYTES - len(raw))
    finally:
        if folder is not None:
            os.close(folder)
    safety.raise_if(safety.check_ranges(gltf, [len(blob)], source))
    return Avatar(gltf, blob, morph_targets(gltf), source, vrm_expressions(gltf))


def _names_files(gltf: dict) -> bool:
    return any(isinstance(item, dict) and isinstance(item.get("uri"), str) and not item["uri"].startswith("data:")
               for kind in ("buffers", "images") for item in (gltf.get(kind) or []))


def parse_container(raw: bytes, source: str) -> tuple[dict, bytes | None]:
    """The JSON and the BIN chunk of a .glb, or the JSON of a .gltf (no chunk)."""
    def bad(why: str):
        return CompileError(error("E501", f"{source} is not a readable glTF file: {why}"))
    if raw[:4] == GLB_MAGIC:
        if len(raw) < 20:
            raise bad("truncated GLB header")
        _, version, length = struct.unpack_from("<4sII", raw, 0)
        if version != 2:
            raise bad(f"GLB version {version}, azeec reads version 2")
        length = min(length, len(raw))
        offset, text, chunk = 12, None, None
        while offset + 8 <= length:
            size, kind = struct.unpack_from("<II", raw, offset)
            body = raw[offset + 8: offset + 8 + size]
            if len(body) < size:
                raise bad("a chunk runs past the end of the file")
            if kind == JSON_CHUNK and text is None:
                text = body
            elif kind == BIN_CHUNK and chunk is None:
                chunk = bytes(body)
            offset += 8 + size + (-size % 4)
        if text is None:
            raise bad("no JSON chunk")
    else:
        text, chunk = raw, None
    try:
        gltf = json.loads(bytes(text).decode("utf-8").rstrip(" \x00"), parse_constant=_no_constant,
                          parse_float=_finite)
    except (UnicodeDecodeError, ValueError) as exc:
        raise bad(f"the JSON does not parse ({exc})") from None
    except RecursionError:
        raise bad("the JSON nests too deeply") from None
    if not isinstance(gltf, dict) or not isinstance(gltf.get("asset"), dict):
        raise bad("no glTF `asset` object")
    if not str(gltf["asset"].get("version", "")).startswith("2."):
        raise bad(f"glTF version {gltf['asset'].get('version')!r}, azeec reads 2.x")
    return gltf, chunk


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number; glTF numbers are finite")


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text[:30]} is beyond the range of a number")
    return value


def read_uri(uri: str, folder: int | None, source: str, what: str, budget: int) -> tuple[bytes, str | None]:
    """Bytes of a data: URI, or of a relative file inside the opened `folder` (a
    descriptor), reached without following any link; (bytes, mime type or None)."""
    import os
    import posixpath

    from azeec.base.limits import MAX_AVATAR_BYTES, read_input

    if uri.startswith("data:"):
        head, _, body = uri.partition(",")
        mime = head[5:].split(";")[0] or None
        try:
            payload = base64.b64decode(body, validate=False) if ";base64" in head else unquote(body).encode("latin-1")
        except (ValueError, UnicodeEncodeError) as exc:
            raise CompileError(error("E502", f"{source}: {what} has a malformed data URI ({exc})")) from None
        return payload, mime
    path = posixpath.normpath(unquote(uri))
    refuse = None
    if folder is None:
        refuse = "the built-in avatar has no folder"
    elif ":" in path.split("/")[0] or path.startswith(("/", "\\")) or "\\" in path or "\x00" in path:
        refuse = "absolute paths and URI schemes are not followed"
    elif path == ".." or path.startswith("../") or path == ".":
        refuse = "it points outside the avatar's folder"
    if refuse:
        raise CompileError(error("E502", f"{source}: refusing {what} URI {uri!r}: {refuse}",
                                 hint="keep buffers and images next to the .gltf, or pack it as a .glb"))
    *dirs, name = path.split("/")
    here = folder
    try:
        for part in dirs:
            try:
                step = os.open(part, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW, dir_fd=here)
            except OSError as exc:
                why = "a folder on its path is a symbolic link (not followed)" if exc.errno in (40, 20) \
                    else exc.strerror
                raise CompileError(error("E502", f"{source}: cannot read {what} {uri!r}: {why}")) from None
            if here != folder:
                os.close(here)
            here = step
        try:
            payload = read_input(name, budget, what, dir_fd=here)
        except CompileError as exc:
            d = exc.diagnostics[0]
            raise CompileError(error("E008" if d.code == "E008" else "E502", f"{source}: {d.message}",
                                     hint=f"an avatar with its buffers and images is at most "
                                     f"{MAX_AVATAR_BYTES // 2 ** 20} MB" if d.code == "E008" else None)) from None
    finally:
        if here != folder:
            os.close(here)
    return payload, MIME_BY_SUFFIX.get(posixpath.splitext(name)[1].lower())


def gather_buffers(gltf: dict, chunk: bytes | None, folder: int | None, source: str,
                   budget: int = 1 << 62) -> tuple[dict, bytes]:
    """One buffer for everything: every buffer, and every image given by URI, packed in order
    (at most `budget` bytes read from files)."""
    buffers = gltf.get("buffers") or []
    if len(buffers) <= 1 and not any("uri" in b for b in buffers) \
            and not any("uri" in im for im in gltf.get("images") or []):
        blob = chunk or b""
        if buffers and len(blob) < buffers[0].get("byteLength", 0):
            raise CompileError(error("E501", f"{source}: the binary chunk is shorter than buffer 0"))
        return gltf, blob
    blob = bytearray()
    bases = []
    for i, buf in enumerate(buffers):
        if "uri" in buf:
            payload, _ = read_uri(buf["uri"], folder, source, f"buffer {i}", budget)
            budget -= len(payload)
        elif i == 0 and chunk is not None:
            payload = chunk
        else:
            raise CompileError(error("E501", f"{source}: buffer {i} has no uri and no GLB chunk"))
        need = int(buf.get("byteLength", len(payload)))
        if len(payload) < need:
            raise CompileError(error("E501", f"{source}: buffer {i} holds {len(payload)} bytes, "
                                             f"byteLength says {need}"))
        blob.extend(b"\x00" * (-len(blob) % ALIGN))
        bases.append(len(blob))
        blob.extend(payload[:need])
    for view in gltf.get("bufferViews") or []:
        b = int(view.get("buffer", 0))
        if not 0 <= b < len(bases):
            raise CompileError(error("E501", f"{source}: a bufferView names buffer {b}, which does not exist"))
        view["byteOffset"] = int(view.get("byteOffset", 0)) + bases[b]
        view["buffer"] = 0
    views = gltf.setdefault("bufferViews", [])
    for i, image in enumerate(gltf.get("images") or []):
        if "uri" not in image:
            continue
        payload, mime = read_uri(image["uri"], folder, source, f"image {i}", budget)
        budget -= len(payload)
        mime = image.get("mimeType") or _sniff(payload) or mime
        if mime is None:
            raise CompileError(error("E501", f"{source}: image {i} ({image['uri']!r}) has no known type"))
        blob.extend(b"\x00" * (-len(blob) % ALIGN))
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(payload)})
        blob.extend(payload)
        del image["uri"]
        image["bufferView"] = len(views) - 1
        image["mimeType"] = mime
    if not views:
        del gltf["bufferViews"]
    blob.extend(b"\x00" * (-len(blob) % 4))
    if blob:
        first = dict(buffers[0]) if buffers else {}
        first.pop("uri", None)
        first["byteLength"] = len(blob)
        gltf["buffers"] = [first]
    else:
        gltf.pop("buffers", None)
    return gltf, bytes(blob)


def _sniff(payload: bytes) -> str | None:
    for magic, mime in MIME.items():
        if payload.startswith(magic):
            return mime
    if payload[:4] == b"RIFF" and payload[8:12] == b"WEBP":
        return "image/webp"
    return None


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
    from azeec.data.profiles import fold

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


def glb_bytes(gltf: dict, blob: bytes | list[bytes]) -> bytes:
    """A GLB container: the JSON chunk (space padded) and the BIN chunk (zero padded).
    The binary may come in pieces; the file is assembled in one copy."""
    text = json.dumps(gltf, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode("utf-8")
    text += b" " * (-len(text) % 4)
    pieces = [blob] if isinstance(blob, (bytes, bytearray, memoryview)) else list(blob)
    size = sum(len(p) for p in pieces)
    out = [b"", struct.pack("<II", len(text), JSON_CHUNK), text]
    if size:
        pieces.append(b"\x00" * (-size % 4))
        size += -size % 4
        out += [struct.pack("<II", size, BIN_CHUNK), *pieces]
    out[0] = struct.pack("<4sII", GLB_MAGIC, 2, sum(len(p) for p in out) + 12)
    return b"".join(out)
