"""The glTF container: what a .glb or .gltf file holds, read into one plain Document (the
JSON as a dict, and one binary buffer), and written back as a .glb.

Everything about the file as a container lives here, once: the GLB header and chunks
(read and written), the JSON (finite numbers only), the URI policy (`data:` URIs and
relative paths inside the file's own folder, opened without following links; absolute
paths, schemes and `..` that escape are refused, E502), gathering every buffer and image
into buffer 0, and decoding accessors (component types, normalized integers as
KHR_mesh_quantization stores them, byteStride, sparse). The checks on an untrusted
document's JSON and ranges are safety's; load_avatar runs them between these steps."""
from __future__ import annotations

import json
import math
import os
import posixpath
import struct
from pathlib import PurePosixPath
from urllib.parse import unquote

import numpy as np

from azeec.base import limits
from azeec.base.diagnostics import CompileError, Diagnostic
from azeec.base.diagnostics import codes as diag
from azeec.base.records import record

GLB_MAGIC, GLB_VERSION, JSON_CHUNK, BIN_CHUNK = b"glTF", 2, 0x4E4F534A, 0x004E4942
ALIGN = 16          # each gathered buffer and image starts on a 16-byte boundary
COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
COMPONENT_BYTES = {kind: np.dtype(dtype).itemsize for kind, dtype in COMPONENTS.items()}
TYPE_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
NORMALIZED_MAX = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}
MIME = {b"\x89PNG": "image/png", b"\xff\xd8\xff": "image/jpeg", b"\xabKTX": "image/ktx2"}
MIME_BY_SUFFIX = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".webp": "image/webp",
                  ".ktx2": "image/ktx2"}
URI_HINT = "keep buffers and images next to the .gltf, or pack it as a .glb"


@record(eq=False, repr=False)
class Document:
    """A glTF document as its file holds it: the JSON (every property kept, unknown ones
    too) with all buffers and images gathered into buffer 0, and that buffer's bytes."""
    gltf: dict
    blob: bytes


# -- GLB chunks --------------------------------------------------------------------------

def glb_problems(raw: bytes, source: str) -> list[Diagnostic]:
    """A GLB's header and chunk lengths against the bytes present (E503); none for a .gltf."""
    if raw[:4] != GLB_MAGIC:
        return []

    def bad(why: str) -> list[Diagnostic]:
        return [diag.malformed_glb(source=source, why=why)]
    if len(raw) < 12:
        return bad(f"the file has {len(raw)} bytes, a GLB header needs 12")
    _, version, length = struct.unpack_from("<4sII", raw, 0)
    if version != GLB_VERSION:
        return bad(f"GLB version {version}, azeec reads version 2")
    if length != len(raw):
        return bad(f"the header declares {length} bytes, the file has {len(raw)}")
    offset, index = 12, 0
    while offset < length:
        if offset + 8 > length:
            return bad(f"chunk {index} has a truncated header at byte {offset}")
        size, kind = struct.unpack_from("<II", raw, offset)
        if offset + 8 + size > length:
            return bad(f"chunk {index} declares {size} bytes, only {length - offset - 8} remain")
        if index == 0 and kind != JSON_CHUNK:
            return bad("the first chunk is not the JSON chunk")
        if index == 1 and kind != BIN_CHUNK:
            return bad("the second chunk is not a BIN chunk")
        offset += 8 + size
        index += 1
    if index == 0:
        return bad("no JSON chunk")
    return []


def split(raw: bytes, source: str) -> tuple[dict, bytes | None]:
    """The JSON and BIN chunk of a .glb, or a .gltf's JSON (no chunk); E501 if unreadable."""
    gltf, at = split_at(raw, source)
    return gltf, chunk_at(raw, at)


def split_at(raw: bytes, source: str) -> tuple[dict, tuple[int, int] | None]:
    """split, with where the BIN chunk is in raw (its offset and length) instead of its bytes."""
    def bad(why: str):
        return CompileError(diag.not_gltf(source=source, why=why))
    if raw[:4] == GLB_MAGIC:
        if len(raw) < 20:
            raise bad("truncated GLB header")
        _, version, length = struct.unpack_from("<4sII", raw, 0)
        if version != GLB_VERSION:
            raise bad(f"GLB version {version}, azeec reads version 2")
        length = min(length, len(raw))
        offset, text, chunk = 12, None, None
        while offset + 8 <= length:
            size, kind = struct.unpack_from("<II", raw, offset)
            if offset + 8 + size > len(raw):
                raise bad("a chunk runs past the end of the file")
            if kind == JSON_CHUNK and text is None:
                text = raw[offset + 8: offset + 8 + size]
            elif kind == BIN_CHUNK and chunk is None:
                chunk = (offset + 8, size)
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


def chunk_at(raw: bytes, at: tuple[int, int] | None) -> bytes | None:
    """The bytes of the chunk split_at found at `at` (None for none)."""
    return bytes(raw[at[0]:at[0] + at[1]]) if at is not None else None


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number; glTF numbers are finite")


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text[:30]} is beyond the range of a number")
    return value


class Deferred:
    """A piece of a GLB's binary made only as the file is written (`make()` yields its
    parts), its length known before: a long animation's weights need not be held twice,
    as keys and as the file's arrays."""
    __slots__ = ("length", "make")

    def __init__(self, length: int, make):
        self.length, self.make = length, make

    def __len__(self) -> int:
        return self.length

    def __iter__(self):
        made = 0
        for part in self.make():
            part = memoryview(part).cast("B")
            made += len(part)
            yield part
        if made != self.length:
            raise AssertionError(f"a deferred piece made {made} bytes, not the {self.length} announced")


class GlbFile:
    """A GLB container as the pieces it is written from: the header, the JSON chunk (space
    padded) and the BIN chunk (zero padded), whose binary may come in pieces. Its lengths are
    known before any byte is written, so a long animation goes to its file piece by piece
    (iterate it) rather than joined into one copy first (bytes() joins it)."""

    def __init__(self, gltf: dict, blob: bytes | list[bytes]):
        text = json.dumps(gltf, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode("utf-8")
        text += b" " * (-len(text) % 4)
        pieces = [blob] if isinstance(blob, (bytes, bytearray, memoryview)) else list(blob)
        size = sum(len(p) for p in pieces)
        out = [b"", struct.pack("<II", len(text), JSON_CHUNK), text]
        if size:
            pieces.append(b"\x00" * (-size % 4))
            size += -size % 4
            out += [struct.pack("<II", size, BIN_CHUNK), *pieces]
        self.size = sum(len(p) for p in out) + 12
        out[0] = struct.pack("<4sII", GLB_MAGIC, GLB_VERSION, self.size)
        self.pieces = out

    def __len__(self) -> int:
        return self.size

    def __iter__(self):
        for piece in self.pieces:
            if isinstance(piece, Deferred):
                yield from piece
            else:
                yield piece

    def __bytes__(self) -> bytes:
        return b"".join(self)


def glb_bytes(gltf: dict, blob: bytes | list[bytes]) -> bytes:
    """A GLB container's bytes (GlbFile, joined in one copy)."""
    return bytes(GlbFile(gltf, blob))


def read_glb(data: bytes, source: str = "the file") -> Document:
    """A .glb that names no files (one azeec wrote): its Document."""
    gltf, chunk = split(data, source)
    return Document(*gather_buffers(gltf, chunk, None, source))


# -- URIs and buffers --------------------------------------------------------------------

def uri_problem(uri) -> str | None:
    """Why a URI is refused, or None: only data: URIs and relative paths inside the folder."""
    if not isinstance(uri, str):
        return "it is not a string"
    if uri.startswith("data:"):
        return None
    path = unquote(uri)
    head = path.split("/")[0]
    if "\x00" in path:
        return "it holds a NUL character"
    if path.startswith(("/", "\\")) or "\\" in path or (len(head) >= 2 and head[1] == ":"):
        return "absolute paths are not followed"
    if ":" in head:
        return f"the {head.split(':')[0]!r} scheme is not followed (only data: URIs and relative paths)"
    depth = 0
    for part in PurePosixPath(path).parts:
        depth += -1 if part == ".." else (0 if part == "." else 1)
        if depth < 0:
            return "it points outside the avatar's folder"
    return None


def names_files(gltf: dict) -> bool:
    """Whether a buffer or an image is a file beside the document (not a data: URI)."""
    return any(isinstance(item, dict) and isinstance(item.get("uri"), str) and not item["uri"].startswith("data:")
               for kind in ("buffers", "images") for item in (gltf.get(kind) or []))


def read_uri(uri: str, folder: int | None, source: str, what: str, budget: int) -> tuple[bytes, str | None]:
    """Bytes of a data: URI, or of a relative file inside the opened `folder` (a
    descriptor), reached without following any link; (bytes, mime type or None)."""
    if uri.startswith("data:"):
        head, _, body = uri.partition(",")
        mime = head[5:].split(";")[0] or None
        import base64   # lazy: only a data: URI needs it (with binascii, 0.75 ms of every start, -X importtime)
        try:
            payload = base64.b64decode(body, validate=False) if ";base64" in head else unquote(body).encode("latin-1")
        except (ValueError, UnicodeEncodeError) as exc:
            raise CompileError(diag.malformed_data_uri(source=source, what=what, exc=exc)) from None
        return payload, mime
    path = posixpath.normpath(unquote(uri))
    refuse = None
    if folder is None:
        refuse = "the built-in avatar has no folder"
    elif ":" in path.split("/")[0] or path.startswith(("/", "\\")) or "\\" in path or "\x00" in path:
        refuse = "absolute paths and URI schemes are not followed"
    elif path == ".." or path.startswith("../") or path == ".":     # "" and "a/.." name the folder itself
        refuse = "it points outside the avatar's folder"
    if refuse:
        raise CompileError(diag.refusing_uri(source=source, what=what, uri=uri, refuse=refuse))
    *dirs, name = path.split("/")
    here = folder
    try:
        for part in dirs:
            try:
                step = os.open(part, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW, dir_fd=here)
            except OSError as exc:
                why = "a folder on its path is a symbolic link (not followed)" if exc.errno in (40, 20) \
                    else exc.strerror
                raise CompileError(diag.cannot_read_uri(source=source, what=what, uri=uri, why=why)) from None
            if here != folder:
                os.close(here)
            here = step
        try:
            payload = limits.read_input(name, budget, what, dir_fd=here,
                                        where=os.path.join(os.path.dirname(source), path))
        except CompileError as exc:
            d = exc.diagnostics[0]
            raise CompileError(diag.avatar_part_too_large(source=source, message=d.message,
                                                          limit=limits.MAX_AVATAR_BYTES // 2 ** 20) if d.code == "E008"
                               else diag.avatar_part_unreadable(source=source, message=d.message)) from None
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
            raise CompileError(diag.bin_chunk_too_short(source=source))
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
            raise CompileError(diag.buffer_without_data(source=source, buffer=i))
        need = int(buf.get("byteLength", len(payload)))
        if len(payload) < need:
            raise CompileError(diag.buffer_shorter_than_declared(source=source, buffer=i, size=len(payload),
                                                                 need=need))
        blob.extend(b"\x00" * (-len(blob) % ALIGN))
        bases.append(len(blob))
        blob.extend(payload[:need])
    for view in gltf.get("bufferViews") or []:
        b = int(view.get("buffer", 0))
        if not 0 <= b < len(bases):
            raise CompileError(diag.view_of_missing_buffer(source=source, buffer=b))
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
            raise CompileError(diag.image_type_unknown(source=source, index=i, uri=image['uri']))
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


# -- accessors ---------------------------------------------------------------------------

def accessor_array(gltf: dict, blob: bytes, index: int) -> np.ndarray:
    """Accessor `index` of a Document, dense or sparse, as float64 of shape (count, width):
    normalized integers scaled to [-1, 1] or [0, 1] as the glTF spec (and
    KHR_mesh_quantization) says, other integers as they are stored."""
    return decode(gltf["accessors"][index], gltf.get("bufferViews") or [], blob)


def decode(acc: dict, views, blob: bytes, normalize: bool = True) -> np.ndarray:
    """One accessor (its JSON) over the document's bufferViews and buffer 0; with
    normalize=False, normalized integers as stored."""
    kind = acc["componentType"]
    dtype = np.dtype(COMPONENTS[kind])
    width, count = TYPE_COMPONENTS[acc["type"]], acc["count"]
    if acc.get("bufferView") is not None:
        view = views[acc["bufferView"]]
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        item = dtype.itemsize * width
        stride = view.get("byteStride") or item
        raw = np.frombuffer(blob, dtype=np.uint8, count=stride * (count - 1) + item if count else 0, offset=start)
        rows = np.lib.stride_tricks.as_strided(raw, shape=(count, item), strides=(stride, 1)) if count else raw
        out = np.frombuffer(np.ascontiguousarray(rows).tobytes(), dtype=dtype).reshape(count, width).astype(float)
    else:
        out = np.zeros((count, width))
    sparse = acc.get("sparse")
    if sparse is not None:
        ind, val, n = sparse["indices"], sparse["values"], sparse["count"]
        iv, vv = views[ind["bufferView"]], views[val["bufferView"]]
        idx = np.frombuffer(blob, dtype=COMPONENTS[ind["componentType"]], count=n,
                            offset=iv.get("byteOffset", 0) + ind.get("byteOffset", 0))
        out[idx.astype(np.int64)] = np.frombuffer(blob, dtype=dtype, count=n * width,
                                                  offset=vv.get("byteOffset", 0) + val.get("byteOffset", 0)
                                                  ).reshape(n, width)
    return dequantize(out, kind) if normalize and acc.get("normalized") and kind in NORMALIZED_MAX else out


def dequantize(stored: np.ndarray, kind: int) -> np.ndarray:
    """What a normalized integer accessor of component type `kind` holds, as float64: the
    stored integer over the type's largest value, signed ones no lower than -1."""
    return np.maximum(stored.astype(np.float64) / NORMALIZED_MAX[kind], -1.0)
