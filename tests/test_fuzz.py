"""Fuzzing: random and mutated sources, templates and lexicons, and structured
avatars (glTF JSON of every type, size and nesting), TOML profiles and rule files,
never crash azeec.

Every case runs azeec in-process and must exit 0, or 1 with at least one
diagnostic line; never 70 (internal error), never another code, never an
exception; a compile that exits 0 wrote a .glb azeec itself reads back. The
default profile is bounded for CI (well under a minute); `make fuzz` sets
AZEEC_FUZZ_EXAMPLES (cases in all, shared among the tests) for a long run and
prints how many cases it tried.
"""
from __future__ import annotations

import contextlib
import io
import os
import re
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from azeec.cli.app import main
from azeec.base.limits import RECURSION_LIMIT

sys.setrecursionlimit(max(sys.getrecursionlimit(), RECURSION_LIMIT))   # as azeec.cli.app's worker sets it

ROOT = Path(__file__).resolve().parent.parent
TESTS = 9                                                   # the @FUZZ tests below share the cases
EXAMPLES = max(1, int(os.environ.get("AZEEC_FUZZ_EXAMPLES", "1250")) // TESTS)
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize="AZEEC_FUZZ_EXAMPLES" not in os.environ,
                suppress_health_check=list(HealthCheck), database=None)
DIAG = re.compile(r"^(\S.*:\d+:\d+|azeec): error\[E\d{3}\]: ", re.M)
TRIED: dict[str, int] = {}

VALID_FUNCTIONAL = [
    "big-threatening(hot())\n",
    "no-worries(sig: hot())\nbig-threatening(hot())\n",
    "sync('SIG, hot(), 'FACE, key(1, cstr(morph('AU12, .5), morph('AU6, .3))), 'start/end, 'SIG:start:-.25, 'SIG:end:0)\n",
    "key(.5, 'motion, 'bell, cstr(morph('AU1, 1)))\n",
]
VALID_VERTICAL = [
    ":big-threatening\n  :hot\n",
    "sync\n 'SIG\n :hot\n 'FACE\n key\n  1\n  cstr\n   morph\n    'AU12\n    .5\n",
]
TOKENS = ["(", ")", ",", ":", "'", "^", "!", "@", ".", '"', "#", "\n", " ", "\t", "sync", "key", "cstr", "morph",
          "azop", "'AU12", "'AU99", ".5", "-1", "1e308", "nan", "hot()", "big-threatening", ":hot", "^sig", "'SIG",
          "'start/end", "'SIG:start:-.25", "'nodefault", "sig:", "'motion", "'bell", "\\", "\x00", "é", "\u202e"]


def run(tmp_path: Path, source: str, *extra: str, name: str = "f.azee") -> tuple[int, str]:
    path = tmp_path / name
    path.write_bytes(source.encode("utf-8", "surrogatepass"))
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(["check", str(path), *extra])
        except SystemExit as exc:  # argparse
            code = exc.code
    return code, err.getvalue()


def assert_clean(code: int, stderr: str, what: str) -> None:
    TRIED[what] = TRIED.get(what, 0) + 1
    assert code in (0, 1), f"exit {code} for {what}:\n{stderr}"
    assert "Traceback" not in stderr and "internal error" not in stderr, stderr
    if code == 1:
        assert DIAG.search(stderr), f"exit 1 without a diagnostic:\n{stderr}"


@st.composite
def mutated(draw, seeds):
    text = draw(st.sampled_from(seeds))
    for _ in range(draw(st.integers(1, 6))):
        pos = draw(st.integers(0, len(text)))
        op = draw(st.sampled_from(["insert", "delete", "replace", "token", "dup"]))
        if op == "insert":
            text = text[:pos] + draw(st.characters(codec="utf-8")) + text[pos:]
        elif op == "delete":
            text = text[:pos] + text[pos + draw(st.integers(1, 5)):]
        elif op == "replace":
            text = text[:pos] + draw(st.sampled_from(TOKENS)) + text[pos + 1:]
        elif op == "token":
            text = text[:pos] + draw(st.sampled_from(TOKENS)) + text[pos:]
        else:
            end = draw(st.integers(pos, len(text)))
            text = text[:pos] + text[pos:end] * draw(st.integers(2, 4)) + text[end:]
    return text


@st.composite
def vertical(draw):
    lines = draw(st.lists(st.tuples(st.integers(0, 6), st.sampled_from(TOKENS[14:] + ["'A", "1", "x"])),
                          min_size=1, max_size=25))
    return "".join(draw(st.sampled_from([" ", "\t"])) * depth + tok.strip() + "\n" for depth, tok in lines)


@FUZZ
@given(st.text(max_size=200))
def test_random_text(tmp_path_factory, text):
    code, err = run(tmp_path_factory.mktemp("t"), text)
    assert_clean(code, err, "random text")


@FUZZ
@given(mutated(VALID_FUNCTIONAL))
def test_mutated_functional(tmp_path_factory, text):
    code, err = run(tmp_path_factory.mktemp("t"), text)
    assert_clean(code, err, "mutated functional")


@FUZZ
@given(mutated(VALID_VERTICAL), st.sampled_from(["auto", "vertical", "functional"]))
def test_mutated_vertical(tmp_path_factory, text, notation):
    code, err = run(tmp_path_factory.mktemp("t"), text, "--notation", notation)
    assert_clean(code, err, "mutated vertical")


@FUZZ
@given(vertical())
def test_random_indentation(tmp_path_factory, text):
    code, err = run(tmp_path_factory.mktemp("t"), text, "--notation", "vertical")
    assert_clean(code, err, "random indentation")


TEMPLATES = sorted((ROOT / "templates").glob("*.azee"))
LEXICON = (ROOT / "templates" / "lexicon.toml").read_text("utf-8")


@FUZZ
@given(st.data())
def test_mutated_templates(tmp_path_factory, data):
    tmp = tmp_path_factory.mktemp("t")
    seed = data.draw(st.sampled_from(TEMPLATES)).read_text("utf-8")
    # keep it small: the first definitions only
    seed = "\n".join(seed.splitlines()[:60]) + "\n"
    rules = tmp / "rules.azee"
    rules.write_bytes(data.draw(mutated([seed])).encode("utf-8", "surrogatepass"))
    code, err = run(tmp, "big-threatening(hot())\nno-worries(hot())\n", "--rules", str(rules))
    assert_clean(code, err, "mutated templates")


@FUZZ
@given(mutated([LEXICON, '[signs]\nhot = 0.8\nmaison = { duration = 1.2, meaning = "house" }\n']))
def test_mutated_lexicons(tmp_path_factory, text):
    tmp = tmp_path_factory.mktemp("t")
    lexicon = tmp / "lex.toml"
    lexicon.write_bytes(text.encode("utf-8", "surrogatepass"))
    code, err = run(tmp, "big-threatening(hot())\nmaison\n", "--lexicon", str(lexicon))
    assert_clean(code, err, "mutated lexicons")


# -- structured inputs: avatars, profiles, rule files ---------------------------
sys.path.insert(0, str(ROOT / "tests" / "avatars"))
import builders  # noqa: E402


def compile_with(tmp: Path, *options: str, source: str = "big-threatening(hot())\nno-worries(hot())\n",
                 command: str = "compile") -> tuple[int, str]:
    src = tmp / "u.azee"
    src.write_text(source)
    args = [command, str(src), "-o", str(tmp / "out.glb"), *options] if command == "compile" else [command, *options]
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(args)
        except SystemExit as exc:
            code = exc.code
    if command == "compile" and code == 0:     # exit 0: a file azeec itself reads back
        from azeec.gltf.avatar import load_avatar
        load_avatar(tmp / "out.glb")
    return code, err.getvalue()


_BASE: dict = {}


def base_avatar() -> tuple[dict, bytes]:
    """The JSON and binary chunk of a small multi-mesh ARKit avatar (built once)."""
    if not _BASE:
        import json
        import struct
        import tempfile
        with tempfile.TemporaryDirectory() as tmp:
            raw = builders.arkit_multimesh(Path(tmp) / "a.glb").read_bytes()
        length = struct.unpack_from("<I", raw, 12)[0]
        _BASE["doc"], _BASE["blob"] = json.loads(raw[20:20 + length]), raw[28 + length:]
    return _BASE["doc"], _BASE["blob"]


json_leaf = st.one_of(st.none(), st.booleans(), st.integers(-3, 70), st.integers(-2 ** 70, 2 ** 70),
                      st.floats(allow_nan=False, allow_infinity=False), st.sampled_from([1e308, -1e308, 0.5, 1e-320]),
                      st.text(max_size=12), st.sampled_from(["0", "VEC3", "SCALAR", "data:,x", "a.bin", "../x",
                                                             "mesh", "weights", "AU12", "mouthSmileLeft"]))
json_value = st.recursive(json_leaf, lambda inner: st.one_of(st.lists(inner, max_size=6),
                                                             st.dictionaries(st.text(max_size=8), inner, max_size=5)),
                          max_leaves=20)
GLTF_KEYS = ["nodes", "meshes", "buffers", "bufferViews", "accessors", "images", "animations", "scenes", "scene",
             "materials", "textures", "samplers", "skins", "extensions", "extensionsUsed", "asset", "extras",
             "mesh", "primitives", "targets", "attributes", "weights", "children", "name", "byteLength",
             "byteOffset", "byteStride", "buffer", "bufferView", "componentType", "count", "type", "sparse",
             "indices", "values", "uri", "mimeType", "channels", "samplers", "targetNames", "VRMC_vrm",
             "expressions", "preset", "custom", "morphTargetBinds", "node", "index", "weight", "version", "min", "max"]


def _paths(doc, prefix=()):
    """Every place in a JSON document, 8 levels deep at most: (path to the container, key or index)."""
    if len(prefix) > 8:
        return
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield prefix, k
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:8]):
            yield prefix, i
            yield from _paths(v, prefix + (i,))


@st.composite
def avatar_documents(draw):
    """The base avatar's JSON with a few changes anywhere: a value of another type,
    a value removed, a key added, a deep nesting, a long array, a VRM extension."""
    import copy
    doc = copy.deepcopy(base_avatar()[0])
    for _ in range(draw(st.integers(1, 4))):
        places = list(_paths(doc))
        where, key = draw(st.sampled_from(places))
        parent = doc
        for step in where:
            parent = parent[step]
        op = draw(st.sampled_from(["replace", "replace", "delete", "add", "deep", "long", "vrm"]))
        if op == "replace":
            parent[key] = draw(json_value)
        elif op == "delete" and isinstance(parent, dict):
            del parent[key]
        elif op == "add" and isinstance(parent, dict):
            parent[draw(st.sampled_from(GLTF_KEYS))] = draw(json_value)
        elif op == "deep":
            depth = draw(st.sampled_from([50, 900, 5_000]))
            parent[key] = _nested(depth, draw(st.booleans()))
        elif op == "long":
            parent[key] = [draw(json_leaf)] * draw(st.sampled_from([100, 10_000]))
        elif op == "vrm":
            binds = draw(st.lists(st.dictionaries(st.sampled_from(["node", "index", "weight"]), json_leaf,
                                                  max_size=3), max_size=3))
            doc["extensions"] = {"VRMC_vrm": {"expressions": {draw(st.sampled_from(["preset", "custom", "x"])): {
                draw(st.sampled_from(["happy", "aa", "blink", ""])): {"morphTargetBinds": binds}}}}}
    return doc


def _nested(depth: int, as_lists: bool):
    value: object = 1
    for _ in range(depth):
        value = [value] if as_lists else {"a": value}
    return value


@FUZZ
@given(avatar_documents(), st.sampled_from(["glb", "gltf"]), st.sampled_from(["compile", "avatar-check"]))
def test_structured_avatars(tmp_path_factory, doc, container, command):
    import json
    import struct
    tmp = tmp_path_factory.mktemp("a")
    blob = base_avatar()[1]
    try:
        text = json.dumps(doc).encode()
    except RecursionError:
        return
    if container == "glb":
        text += b" " * (-len(text) % 4)
        body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(blob), 0x004E4942) + blob
        path = tmp / "a.glb"
        path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
    else:
        buffers = doc.get("buffers") if isinstance(doc, dict) else None
        if isinstance(buffers, list) and buffers and isinstance(buffers[0], dict):
            buffers[0]["uri"] = "a.bin"
        (tmp / "a.bin").write_bytes(blob)
        path = tmp / "a.gltf"
        path.write_text(json.dumps(doc))
    options = ["--avatar", str(path)] if command == "compile" else [str(path)]
    code, err = compile_with(tmp, *options, command=command)
    assert_clean(code, err, f"structured avatars ({command})")


PROFILE_FIELDS = ["name", "title", "kind", "priority", "extends", "separators", "sides", "names", "stand_in",
                  "vocabulary", "morph"]
toml_leaf = st.one_of(st.booleans(), st.integers(-2000, 2000), st.integers(-2 ** 63, 2 ** 63 - 1),
                      st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e308, 0.5, 11.0]),
                      st.text(max_size=10), st.sampled_from(["table", "facs", "identity", "arkit", "vrm", "azee",
                                                             "nope", "AU12", "mouthSmileLeft", "L", "_"]))


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if value != value else ("inf" if value == float("inf") else "-inf" if value == float("-inf")
                                             else repr(value))
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        import json
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + " }"


def _toml_key(key: str) -> str:
    import json
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else json.dumps(key)


toml_value = st.recursive(toml_leaf, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)), max_leaves=10)
MORPH_NAMES = ["AU12", "AU4", "AU43", "AU12_L", "AU6", "tongue_out", "AU999", "au12", "x"]
ARKIT_TARGETS = ["mouthSmileLeft", "mouthSmileRight", "browDownLeft", "jawOpen", "eyeBlinkLeft", "nothing"]


@st.composite
def profiles(draw):
    """A profile as TOML: typed fields (right and wrong), and [morph] mappings."""
    lines = []
    for field in draw(st.lists(st.sampled_from(PROFILE_FIELDS[:-1]), max_size=5, unique=True)):
        value = draw(st.one_of(toml_value, st.sampled_from([{"L": ["l", "left"]}, {"4": ["Brow"]}, {"4": 6}, 30])))
        lines.append(f"{field} = {_toml_value(value)}")
    for morph in draw(st.lists(st.sampled_from(MORPH_NAMES), max_size=4, unique=True)):
        gains = draw(st.dictionaries(st.sampled_from(ARKIT_TARGETS), st.one_of(toml_leaf, st.floats(-12, 12)),
                                     min_size=0, max_size=3))
        spec = draw(st.sampled_from([{"exact": gains}, {"approx": gains, "note": "n"}, [{"exact": gains}], [], gains,
                                     {"exact": gains, "approx": gains}]))
        lines.append(f"morph.{_toml_key(morph)} = {_toml_value(spec)}")
    return "\n".join(lines) + "\n"


@FUZZ
@given(profiles(), st.sampled_from([None, "arkit", "facs"]))
def test_structured_profiles(tmp_path_factory, text, forced):
    tmp = tmp_path_factory.mktemp("p")
    avatar = builders.arkit_multimesh(tmp / "a.glb")
    profile = tmp / "p.toml"
    profile.write_text(text)
    extra = ["--profile", forced] if forced else []
    code, err = compile_with(tmp, "--avatar", str(avatar), "--profile-file", str(profile), *extra)
    assert_clean(code, err, "structured profiles")


RULE_NAMES = ["t", "u", "v", "hot", "big-threatening", "sync", "key", "place", "nothing", "r-1", "x"]


@st.composite
def expressions(draw, params, depth=0):
    """A vertical-notation expression: rules, natives and ^references, nested."""
    kinds = ["ref", "sign", "morph"] + (["rule", "cstr", "key", "sync"] if depth < 4 else [])
    kind = draw(st.sampled_from(kinds if params else [k for k in kinds if k != "ref"]))
    pad = " " * (depth + 1)
    if kind == "ref":
        return f"{pad}^{draw(st.sampled_from(params))}\n"
    if kind == "sign":
        return f"{pad}:{draw(st.sampled_from(['hot', 'maison', 'x']))}\n"
    if kind == "morph":
        return (f"{pad}:morph\n{pad} '{draw(st.sampled_from(['AU12', 'AU4', 'AU99']))}\n"
                f"{pad} {draw(st.sampled_from(['.5', '1', '-1', '2', '1e308', 'x']))}\n")
    if kind == "cstr":
        return f"{pad}:cstr\n" + "".join(draw(expressions(params, depth + 1)) for _ in range(draw(st.integers(0, 3))))
    if kind == "key":
        return (f"{pad}:key\n{pad} {draw(st.sampled_from(['1', '.5', '0', '300000']))}\n"
                + draw(expressions(params, depth + 1)))
    if kind == "sync":
        body = "".join(f"{pad} 'B{i}\n" + draw(expressions(params, depth + 1)) for i in range(draw(st.integers(0, 3))))
        return f"{pad}:sync\n{body}"
    return f"{pad}:{draw(st.sampled_from(RULE_NAMES))}\n" + "".join(
        draw(expressions(params, depth + 1)) for _ in range(draw(st.integers(0, 2))))


@st.composite
def rule_files(draw):
    """Definitions: a name, azop, parameters with 'nodefault or a default, a body."""
    out = []
    for name in draw(st.lists(st.sampled_from(RULE_NAMES), min_size=1, max_size=4)):
        params = draw(st.lists(st.sampled_from(["sig", "x", "a"]), max_size=2, unique=True))
        text = f"{name}\nazop\n"
        for p in params:
            text += f" '{p}\n" + (" 'nodefault\n" if draw(st.booleans()) else draw(expressions([], 0)))
        text += draw(expressions(params, 0))
        out.append(text)
    return "".join(out)


@FUZZ
@given(rule_files(), st.sampled_from(["t()\n", "t(hot())\nu(hot(), hot())\n", ":v\n :hot\n", "big-threatening(hot())\n"]))
def test_structured_rule_files(tmp_path_factory, rules_text, source):
    tmp = tmp_path_factory.mktemp("r")
    rules = tmp / "rules.azee"
    rules.write_text(rules_text)
    code, err = compile_with(tmp, "--rules", str(rules), source=source)
    assert_clean(code, err, "structured rule files")


@pytest.fixture(scope="module", autouse=True)
def report_count():
    yield
    total = sum(TRIED.values())
    line = f"fuzz: {total} cases (" + ", ".join(f"{k}: {v}" for k, v in sorted(TRIED.items())) + ")"
    print("\n" + line)
    out = os.environ.get("AZEEC_FUZZ_REPORT")
    if out:
        Path(out).write_text(line + "\n")
