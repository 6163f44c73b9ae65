"""Checks on glTF documents azeec did not write (a user's --avatar), before any of
their numbers are trusted; they run on what the container read (azeec/gltf/container.py,
which also checks the GLB chunk lengths, E503).

Every length a document declares is checked against the bytes present: each
buffer's byteLength against its data, each bufferView against its buffer, each
accessor (and sparse accessor) against its bufferView. URIs are refused unless
the container's policy allows them (`data:` URIs, relative paths inside the folder).
Before any of that, `check_schema` holds every object azeec reads (nodes, meshes,
primitives, buffers, views, accessors, images, animations, extensions, VRM
expressions) to the JSON types the glTF schema gives them (E505).
The functions return diagnostics (E502 URI, E504 ranges, E505 types);
`raise_if` raises them as one CompileError.
"""
from __future__ import annotations

from azeec.base.diagnostics import CompileError, Diagnostic
from azeec.base.diagnostics import codes as diag
from azeec.base.limits import MAX_GAIN
from azeec.gltf.container import COMPONENT_BYTES, TYPE_COMPONENTS, uri_problem

MAX_REPORTED = 20   # a hostile file can be wrong everywhere; say so, briefly


def _count(value) -> int | None:
    """A non-negative integer from JSON, or None."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        return None
    return value


def check_uris(gltf: dict, source: str) -> list[Diagnostic]:
    found = []
    for kind in ("buffers", "images"):
        items = gltf.get(kind)
        for i, item in enumerate(items if isinstance(items, list) else []):
            if isinstance(item, dict) and "uri" in item:
                why = uri_problem(item["uri"])
                if why:
                    shown = repr(item["uri"]) if isinstance(item["uri"], str) and len(item["uri"]) < 120 else "..."
                    found.append(diag.refusing_uri_at(source=source, kind=kind[:-1], index=i, uri=shown, why=why))
    return found


def check_ranges(gltf: dict, buffer_sizes: list[int], source: str) -> list[Diagnostic]:
    """bufferViews inside their buffers, accessors inside their bufferViews.
    buffer_sizes: the bytes actually present for each buffer."""
    found: list[Diagnostic] = []

    def bad(message: str) -> None:
        found.append(diag.gltf_range_problem(source=source, message=message))

    buffers = gltf.get("buffers") if isinstance(gltf.get("buffers"), list) else []
    for i, buf in enumerate(buffers):
        declared = _count(buf.get("byteLength")) if isinstance(buf, dict) else None
        if declared is None:
            bad(f"buffer {i} has no valid byteLength")
        elif i < len(buffer_sizes) and declared > buffer_sizes[i]:
            bad(f"buffer {i} declares {declared} bytes, its data has {buffer_sizes[i]}")
    sizes = [min(_count(b.get("byteLength")) or 0, buffer_sizes[i] if i < len(buffer_sizes) else 0)
             if isinstance(b, dict) else 0 for i, b in enumerate(buffers)]
    views = gltf.get("bufferViews") if isinstance(gltf.get("bufferViews"), list) else []
    view_lengths: list[int | None] = []
    for i, view in enumerate(views):
        view_lengths.append(None)
        if not isinstance(view, dict):
            bad(f"bufferView {i} is not an object")
            continue
        b, off, n = _count(view.get("buffer")), _count(view.get("byteOffset", 0)), _count(view.get("byteLength"))
        if b is None or b >= len(buffers):
            bad(f"bufferView {i} names buffer {view.get('buffer')!r}, which does not exist")
        elif off is None or n is None:
            bad(f"bufferView {i} has an invalid byteOffset or byteLength")
        elif off + n > sizes[b]:
            bad(f"bufferView {i} (bytes {off}..{off + n}) runs past the end of buffer {b} ({sizes[b]} bytes)")
        else:
            view_lengths[i] = n
        if len(found) >= MAX_REPORTED:
            return found

    def span_ok(what: str, view_index, offset, count, element: int, stride=None) -> None:
        v, off, n = _count(view_index), _count(offset if offset is not None else 0), _count(count)
        if v is None or v >= len(views):
            bad(f"{what} names bufferView {view_index!r}, which does not exist")
            return
        if off is None or n is None:
            bad(f"{what} has an invalid byteOffset or count")
            return
        length = view_lengths[v]
        if length is None or n == 0:
            return
        step = _count(stride) or element
        need = off + step * (n - 1) + element
        if need > length:
            bad(f"{what} needs {need} bytes of bufferView {v}, which has {length}")

    accessors = gltf.get("accessors") if isinstance(gltf.get("accessors"), list) else []
    for i, acc in enumerate(accessors):
        if not isinstance(acc, dict):
            bad(f"accessor {i} is not an object")
            continue
        csize = COMPONENT_BYTES.get(acc.get("componentType"))
        comps = TYPE_COMPONENTS.get(acc.get("type"))
        count = _count(acc.get("count"))
        if csize is None or comps is None or count is None:
            bad(f"accessor {i} has an invalid componentType, type or count")
            continue
        if "bufferView" in acc:
            view = views[acc["bufferView"]] if _count(acc["bufferView"]) is not None \
                and acc["bufferView"] < len(views) and isinstance(views[acc["bufferView"]], dict) else {}
            span_ok(f"accessor {i}", acc["bufferView"], acc.get("byteOffset"), count, csize * comps,
                    view.get("byteStride"))
        sparse = acc.get("sparse")
        if isinstance(sparse, dict):
            n = _count(sparse.get("count"))
            if n is None or n > count:
                bad(f"accessor {i}'s sparse count {sparse.get('count')!r} is not between 0 and {count}")
            else:
                ind, val = sparse.get("indices") or {}, sparse.get("values") or {}
                isize = COMPONENT_BYTES.get(ind.get("componentType")) if isinstance(ind, dict) else None
                if isize is None or not isinstance(val, dict):
                    bad(f"accessor {i}'s sparse indices or values are malformed")
                else:
                    span_ok(f"accessor {i}'s sparse indices", ind.get("bufferView"), ind.get("byteOffset"), n,
                            isize)
                    span_ok(f"accessor {i}'s sparse values", val.get("bufferView"), val.get("byteOffset"), n,
                            csize * comps)
        if len(found) >= MAX_REPORTED:
            found.append(diag.more_problems_not_shown(source=source))
            return found
    return found


# Field -> expected kind, per glTF object azeec reads. "index:X" is an index into the
# top-level array X; "numbers" an array of numbers; "any" is left alone (extras).
SCHEMA = {
    "nodes": {"mesh": "index:meshes", "children": "indices:nodes", "skin": "index:skins", "camera": "index:cameras",
              "name": "str", "weights": "numbers", "matrix": "numbers", "translation": "numbers",
              "rotation": "numbers", "scale": "numbers", "extensions": "dict"},
    "meshes": {"primitives": "list", "weights": "numbers", "name": "str", "extensions": "dict"},
    "buffers": {"byteLength": "int", "uri": "str", "name": "str", "extensions": "dict"},
    "bufferViews": {"buffer": "int", "byteOffset": "int", "byteLength": "int", "byteStride": "int",
                    "target": "int", "name": "str", "extensions": "dict"},
    "accessors": {"bufferView": "int", "byteOffset": "int", "componentType": "int", "count": "int", "type": "str",
                  "normalized": "bool", "sparse": "dict", "min": "numbers", "max": "numbers", "name": "str",
                  "extensions": "dict"},
    "images": {"uri": "str", "mimeType": "str", "bufferView": "index:bufferViews", "name": "str",
               "extensions": "dict"},
    "animations": {"channels": "list", "samplers": "list", "name": "str", "extensions": "dict"},
    "scenes": {"nodes": "indices:nodes", "name": "str", "extensions": "dict"},
    "materials": {"name": "str", "extensions": "dict"},
    "textures": {"source": "index:images", "sampler": "index:samplers", "extensions": "dict"},
    "samplers": {}, "skins": {"joints": "indices:nodes"}, "cameras": {},
}
PRIMITIVE = {"attributes": "dict", "targets": "list", "indices": "index:accessors", "material": "index:materials",
             "mode": "int", "extensions": "dict"}
MAX_SCHEMA_REPORTED = MAX_REPORTED


def check_schema(gltf: dict, source: str) -> list[Diagnostic]:
    """The JSON type of every field azeec reads, before it reads any (E505)."""
    found: list[Diagnostic] = []

    def bad(where: str, what: str, value) -> None:
        if len(found) < MAX_SCHEMA_REPORTED:
            found.append(diag.gltf_wrong_type(source=source, where=where, what=what, found=_json_type(value)))

    def fits(value, kind: str) -> str | None:
        """None if `value` is of `kind`, else what it should be."""
        name, _, array = kind.partition(":")
        if name == "any":
            return None
        if name == "str":
            return None if isinstance(value, str) else "a string"
        if name == "dict":
            return None if isinstance(value, dict) else "an object"
        if name == "list":
            return None if isinstance(value, list) else "an array"
        if name == "bool":
            return None if isinstance(value, bool) else "true or false"
        if name == "numbers":
            ok = isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
            return None if ok else "an array of numbers"
        if name in ("int", "index"):
            ok = isinstance(value, int) and not isinstance(value, bool) and value >= 0
            if ok and name == "index":
                target = gltf.get(array)
                ok = isinstance(target, list) and value < len(target)
                return None if ok else f"the index of one of its {array}"
            return None if ok else "an integer, 0 or more"
        if name == "indices":
            target = gltf.get(array)
            ok = isinstance(value, list) and all(isinstance(v, int) and not isinstance(v, bool) and isinstance(
                target, list) and 0 <= v < len(target) for v in value)
            return None if ok else f"an array of indices of its {array}"
        raise ValueError(kind)

    def fields(obj, spec: dict, where: str) -> None:
        if not isinstance(obj, dict):
            bad(where, "an object", obj)
            return
        for key, kind in spec.items():
            if key in obj and (what := fits(obj[key], kind)):
                bad(f"{where}.{key}", what, obj[key])

    for key in ("extensions", "extras"):
        if key == "extensions" and key in gltf and not isinstance(gltf[key], dict):
            bad("extensions", "an object", gltf[key])
    for key in ("extensionsUsed", "extensionsRequired"):
        if key in gltf and not (isinstance(gltf[key], list) and all(isinstance(v, str) for v in gltf[key])):
            bad(key, "an array of strings", gltf[key])
    if "scene" in gltf and (what := fits(gltf["scene"], "index:scenes")):
        bad("scene", what, gltf["scene"])
    for array, spec in SCHEMA.items():
        if array not in gltf:
            continue
        items = gltf[array]
        if not isinstance(items, list):      # null included: glTF has no null arrays
            bad(array, "an array", items)
            continue
        for i, obj in enumerate(items):
            fields(obj, spec, f"{array}[{i}]")
            if array == "meshes" and isinstance(obj, dict) and isinstance(obj.get("primitives"), list):
                for j, prim in enumerate(obj["primitives"]):
                    fields(prim, PRIMITIVE, f"meshes[{i}].primitives[{j}]")
                    for k, target in enumerate(prim.get("targets") or [] if isinstance(prim, dict) else []):
                        if not isinstance(target, dict):
                            bad(f"meshes[{i}].primitives[{j}].targets[{k}]", "an object", target)
            if array == "animations" and isinstance(obj, dict):
                for part in ("channels", "samplers"):
                    for k, item in enumerate(obj.get(part) if isinstance(obj.get(part), list) else []):
                        if not isinstance(item, dict):
                            bad(f"animations[{i}].{part}[{k}]", "an object", item)
    vrm = gltf.get("extensions", {}).get("VRMC_vrm") if isinstance(gltf.get("extensions"), dict) else None
    if vrm is not None:
        _check_vrm(vrm, fits, bad)
    return found


def _check_vrm(vrm, fits, bad) -> None:
    """VRM 1.0 expressions: the only part of VRMC_vrm azeec reads."""
    if not isinstance(vrm, dict):
        bad("extensions.VRMC_vrm", "an object", vrm)
        return
    groups = vrm.get("expressions", {})
    if not isinstance(groups, dict):
        bad("extensions.VRMC_vrm.expressions", "an object", groups)
        return
    for group in ("preset", "custom"):
        exprs = groups.get(group, {})
        where = f"extensions.VRMC_vrm.expressions.{group}"
        if not isinstance(exprs, dict):
            bad(where, "an object", exprs)
            continue
        for name, expr in exprs.items():
            if not isinstance(expr, dict):
                bad(f"{where}.{name}", "an object", expr)
                continue
            binds = expr.get("morphTargetBinds", [])
            if not isinstance(binds, list):
                bad(f"{where}.{name}.morphTargetBinds", "an array", binds)
                continue
            for k, b in enumerate(binds):
                at = f"{where}.{name}.morphTargetBinds[{k}]"
                if not isinstance(b, dict):
                    bad(at, "an object", b)
                    continue
                for key, kind in (("node", "index:nodes"), ("index", "int")):
                    if (what := fits(b.get(key), kind)):
                        bad(f"{at}.{key}", what, b.get(key))
                w = b.get("weight", 1.0)
                if not isinstance(w, (int, float)) or isinstance(w, bool) or not abs(w) <= MAX_GAIN:
                    bad(f"{at}.weight", f"a number between -{MAX_GAIN:g} and {MAX_GAIN:g}", w)


def _json_type(value) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return f"the number {value!r}" if len(repr(value)) < 24 else "a number"
    if isinstance(value, str):
        return f"the string {value!r}" if len(value) < 24 else "a string"
    return {list: "an array", dict: "an object", type(None): "null"}.get(type(value), type(value).__name__)


def raise_if(diagnostics: list[Diagnostic]) -> None:
    if diagnostics:
        raise CompileError(diagnostics)


def declared_sizes(gltf: dict, chunk: bytes | None) -> list[int]:
    """Bytes present per buffer before the buffers are gathered: the GLB chunk
    for buffer 0 without a URI; external ones are checked once read."""
    buffers = gltf.get("buffers") if isinstance(gltf.get("buffers"), list) else []
    sizes = []
    for i, buf in enumerate(buffers):
        if isinstance(buf, dict) and "uri" not in buf and i == 0:
            sizes.append(len(chunk or b""))
        else:
            sizes.append(1 << 62)
    return sizes
