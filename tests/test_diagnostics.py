"""Every diagnostic code: an input that causes it, its span, and its place in
docs/diagnostics.md."""
from __future__ import annotations

import json
import re
import struct
import sys
from pathlib import Path

import pytest

from conftest import cli
from azeec.base.diagnostics import CompileError, Span
from azeec.base.diagnostics import codes as diag
from azeec.base.diagnostics.codes import CODES, MESSAGES

ROOT = Path(__file__).resolve().parent.parent
CODE = re.compile(r"\b([EW]\d{3})\b")
LINE = re.compile(r"^(?P<where>\S.*?:\d+:\d+|azeec): (?P<sev>error|warning)\[(?P<code>[EW]\d{3})\]: (?P<msg>.*)$", re.M)

CSTR = "key(1, cstr(morph('AU12, .5)))"
RULES_CYCLE = "ping\nazop\n 'sig\n 'nodefault\n :pong\n  ^sig\npong\nazop\n 'sig\n 'nodefault\n :ping\n  ^sig\n"




def glb(doc_json: bytes, blob: bytes = b"", declared: int | None = None) -> bytes:
    doc_json += b" " * (-len(doc_json) % 4)
    body = struct.pack("<II", len(doc_json), 0x4E4F534A) + doc_json
    if blob:
        body += struct.pack("<II", len(blob), 0x004E4942) + blob
    return struct.pack("<4sII", b"glTF", 2, declared if declared is not None else 12 + len(body)) + body


# code -> (source, extra files {name: text or bytes}, extra CLI options, command, expected line:col or None)
CASES = {
    "E001": ("big-threatening(hot(),, )\n", {}, [], "check", "1:23"),
    "E002": ("with-surprise(hot()\n", {}, [], "check", "1:20"),
    "E003": (":big-threatening\n    :hot\n  :hot\n", {}, [], "check", "3:1"),
    "E004": ("1\n :hot\n", {}, [], "check", "2:2"),
    "E005": ("sync\n 'A\n  :hot\n  :hot\n", {}, [], "check", "2:2"),
    "E006": ("hot()\n", {"r.azee": "azop\n 'x\n"}, ["--rules", "r.azee"], "check", "1:1"),
    "E010": ("'x\n  :hot\n", {}, [], "check", "1:1"),
    "E011": ("info-about(:âge, ?info)\n", {}, [], "check", "1:18"),
    "E007": ("sync('A, " * 10_001 + "hot()" + ")" * 10_001 + "\n", {}, [], "check", None),
    "E101": ("big-threatning(hot())\n", {}, [], "check", "1:1"),
    "E102": ("big-threatening()\n", {}, [], "check", "1:1"),
    "E103": ("big-threatening(hot(), sug: hot())\n", {}, [], "check", "1:24"),
    "E104": ("big-threatening(hot(), hot())\n", {}, [], "check", "1:24"),
    "E105": ("big-threatening(2)\n", {}, [], "check", "1:17"),
    "E106": ("key(1, cstr(morph('AU121, .5)))\n", {}, [], "check", "1:19"),
    "E107": ("hot()\n", {"r.azee": RULES_CYCLE}, ["--rules", "r.azee"], "check", None),
    "E108": ("^x\n", {}, [], "check", "1:1"),
    "E109": ("sync(hot())\n", {}, [], "check", "1:6"),
    "E110": ("big-threatening(sig: hot(), sig: hot())\n", {}, [], "check", "1:29"),
    "E111": ("key(1, cstr(morph('AU12, 5)))\n", {}, [], "check", "1:26"),
    "E112": ("hot(1)\n", {}, [], "check", "1:5"),
    "E113": ("key(1, cstr(morph()))\n", {}, [], "check", "1:13"),
    "E114": ("key(1, 'motion, 'wobble, cstr(morph('AU12, .5)))\n", {}, [], "check", "1:17"),
    "E115": ("azop('x, hot())\n", {}, [], "check", "1:1"),
    "E117": ("key(1e308, cstr(morph('AU12, .5)))\n", {}, [], "check", "1:1"),
    "E301": (None, {}, [], "check", None),
    "E302": (b"hot()\n\xff\n", {}, [], "check", "2:1"),
    "E303": ("hot()\n", {}, ["-o", "{src}"], "compile", None),
    "E304": ("hot()\n", {"blocker": "x"}, ["-o", "blocker/out.glb"], "compile", None),
    "E308": ("hot()\n", {}, ["{src}", "-o", "./"], "compile", None),
    "E309": ("hot()\n", {}, ["{src}"], "compile", None),
    "E310": ("hot()\n", {}, ["--profile", "no-such-profile"], "compile", None),
    "E311": ("hot()\n", {}, ["--profile-file", "missing.toml"], "compile", None),
    "E312": ("hot()\n", {"p.toml": "[[[\n"}, ["--profile-file", "p.toml"], "compile", None),
    "E402": ("hot()\n", {"r.azee": "thing\nazop\n"}, ["--rules", "r.azee"], "check", "2:1"),
    "E403": ("hot()\n", {"l.toml": "[signs]\nhot = 0\n"}, ["--lexicon", "l.toml"], "check", "2:1"),
    "E404": ("hot()\n", {"c.toml": "group = 3\n"}, ["--combine", "c.toml"], "compile", None),
    "E501": ("hot()\n", {"a.glb": b"not a gltf"}, ["--avatar", "a.glb"], "compile", None),
    "E502": ("hot()\n", {"a.gltf": b'{"asset":{"version":"2.0"},"buffers":[{"uri":"/etc/passwd","byteLength":4}]}'},
             ["--avatar", "a.gltf"], "compile", None),
    "E503": ("hot()\n", {"a.glb": glb(b'{"asset":{"version":"2.0"}}', declared=999)}, ["--avatar", "a.glb"],
             "compile", None),
    "E504": ("hot()\n", {"a.glb": glb(b'{"asset":{"version":"2.0"},"buffers":[{"byteLength":8}],'
                                      b'"bufferViews":[{"buffer":0,"byteOffset":4,"byteLength":64}]}', b"\0" * 8)},
             ["--avatar", "a.glb"], "compile", None),
    "W101": ("big-threatening(gloubiboulga())\n", {}, [], "check", "1:17"),
    "W102": ("key(1, cstr(place(), morph('AU12, .5)))\n", {}, [], "check", "1:13"),
    "W103": ("key(1, cstr(morph('fist_close, 1)))\n", {}, [], "check", "1:19"),
    "W104": ("hot()\n", {"l.toml": "[signs]\nmaison = 1\nMaison = 1.1\n"}, ["--lexicon", "l.toml"], "check", "3:1"),
    "W201": ("key(1, cstr(morph('AU12, 1), morph('AU12, 1)))\n", {}, [], "check", None),
    "W203": ("sync('A, key(.001, cstr(morph('AU12, .5))))\n", {}, [], "check", "1:1"),
}


def _case(tmp_path, monkeypatch, code) -> tuple[list, Path, str | None]:
    """The files of CASES[code] in tmp_path: (the command line, the source, the expected line:col)."""
    source, files, options, command, where = CASES[code]
    monkeypatch.chdir(tmp_path)
    src = tmp_path / "u.azee"
    if source is not None:
        src.write_bytes(source if isinstance(source, bytes) else source.encode())
    for name, body in files.items():
        (tmp_path / name).write_bytes(body if isinstance(body, bytes) else body.encode())
    options = [o.replace("{src}", str(src)) for o in options]
    out = ["-o", str(tmp_path / "u.glb")] if command == "compile" and "-o" not in options else []
    return [command, src, *out, *options], src, where


@pytest.mark.parametrize("code", sorted(CASES))
def test_each_code(tmp_path, monkeypatch, code):
    args, src, where = _case(tmp_path, monkeypatch, code)
    status, stderr = cli(*args)
    found = [m for m in LINE.finditer(stderr) if m["code"] == code]
    assert found, f"no {code} in:\n{stderr}"
    assert "Traceback" not in stderr
    if code.startswith("E"):
        assert status == {"E303": 2, "E304": 3, "E308": 2, "E309": 2}.get(code, 1), stderr
        assert not (tmp_path / "u.glb").exists()
    else:
        assert status == 0, stderr
    if where is not None:
        assert found[0]["where"] == f"{src}:{where}" or found[0]["where"].endswith(f":{where}"), stderr


def test_e008_file_too_large(tmp_path):
    from azeec.base.limits import MAX_FILE_BYTES
    src = tmp_path / "big.azee"
    src.write_bytes(b"hot()\n" * (MAX_FILE_BYTES // 6 + 1))
    status, stderr = cli("check", src)
    assert status == 1 and f"{src}:1:1: error[E008]" in stderr


def test_e009_out_of_memory_is_a_diagnostic(tmp_path, monkeypatch):
    import azeec.cli.commands

    def boom(*args, **kwargs):
        raise MemoryError
    monkeypatch.setattr(azeec.cli.commands, "compile_file", boom)
    src = tmp_path / "u.azee"
    src.write_text("hot()\n")
    status, stderr = cli("check", src)
    assert status == 1 and "azeec: error[E009]" in stderr and "Traceback" not in stderr


def test_e116_expansion_budget(tmp_path, monkeypatch):
    import azeec.pipeline.resolve
    monkeypatch.setattr(azeec.pipeline.resolve, "MAX_PLACEMENTS", 50)
    src = tmp_path / "u.azee"
    src.write_text("big-threatening(" * 40 + "hot()" + ")" * 40 + "\n")
    status, stderr = cli("check", src)
    assert status == 1 and f"{src}:1:" in stderr and "error[E116]" in stderr


def test_e305_plot_without_matplotlib(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)     # `import matplotlib` fails, as when not installed
    src = tmp_path / "u.azee"
    src.write_text("big-threatening(hot())\n")
    status, stderr = cli("plot", src, "-o", tmp_path / "u.png")
    assert status == 3 and "error[E305]" in stderr and "internal error" not in stderr
    assert not (tmp_path / "u.png").exists()


def test_e401_and_e405_malformed_builtin_data():
    from azeec.data.motions import read_motions
    from azeec.data.morphset import parse_morphset
    with pytest.raises(CompileError) as info:
        parse_morphset("[[morph]]\nid = 'AU1'\n", "morphsets/x.toml")
    assert info.value.diagnostics[0].code == "E401"
    with pytest.raises(CompileError) as info:
        read_motions("[motion.default]\nkind = 'wobble'\n", "templates/motion.toml")
    assert info.value.diagnostics[0].code == "E405"


def test_several_errors_in_one_run(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text("big-threatning(hot())\nbig-threatening(hot(), sug: hot(), hot())\n"
                   "key(1, cstr(morph('AU121, .5)))\n")
    status, stderr = cli("check", src)
    codes = [m["code"] for m in LINE.finditer(stderr)]
    assert status == 1 and {"E101", "E103", "E104", "E106"} <= set(codes), stderr


def test_lexicon_errors_carry_line_and_column_and_all_are_reported(tmp_path):
    lex = tmp_path / "l.toml"
    lex.write_text("[signs]\n  hot = 0\nmaison = 1.0\n  cold = -1\n")
    src = tmp_path / "u.azee"
    src.write_text("hot()\n")
    status, stderr = cli("check", src, "--lexicon", lex)
    assert status == 1
    assert f"{lex}:2:3: error[E403]" in stderr and f"{lex}:4:3: error[E403]" in stderr
    lex.write_text("[signs]\nhot = \n")
    status, stderr = cli("check", src, "--lexicon", lex)
    assert status == 1 and re.search(rf"{re.escape(str(lex))}:2:\d+: error\[E403\]: malformed TOML", stderr)


def test_hints_name_the_nearest_candidates(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text("big-threatning(hot())\nbig-threatening(sog: hot())\nkey(1, cstr(morph('AU121, .5)))\n")
    _, stderr = cli("check", src)
    assert "did you mean big-threatening" in stderr
    assert "did you mean sig" in stderr or "expected big-threatening(sig)" in stderr
    assert "'AU12" in stderr


def _documented() -> dict[str, tuple[str, str]]:
    """code -> (title, severity) as docs/diagnostics.md gives them under `### CODE: title`."""
    text = (ROOT / "docs" / "diagnostics.md").read_text("utf-8")
    return {m[1]: (m[2], m[3]) for m in re.finditer(r"^### ([EW]\d{3}): (.*)\nSeverity: (\w+)", text, re.M)}


def test_every_code_of_the_table_is_documented_with_its_title_and_severity_and_nothing_else():
    documented = _documented()
    table = {code: (c.title, c.severity.value) for code, c in CODES.items()}
    assert len(table) >= 60 and len(documented) == len(re.findall(
        r"^### ", (ROOT / "docs" / "diagnostics.md").read_text("utf-8"), re.M))
    assert sorted(table.keys() - documented.keys()) == [], "codes missing from docs/diagnostics.md"
    assert sorted(documented.keys() - table.keys()) == [], "documented codes not in the table"
    assert {c: t for c, t in table.items() if documented[c] != t} == {}, "titles or severities differ"


def _used(name: str, text: str) -> bool:
    return re.search(rf"\bdiag\.{name}\b", text) is not None


def test_every_message_of_the_table_is_said_somewhere_and_nothing_else_is():
    """No raise site builds its own text: each diagnostic is a message of the table."""
    sources = {p: p.read_text("utf-8") for p in sorted((ROOT / "azeec").rglob("*.py"))
               if "base/diagnostics" not in p.as_posix()}
    text = "\n".join(sources.values())
    assert len(MESSAGES) >= 140
    assert [n for n in MESSAGES if not _used(n, text)] == [], "messages of the table nobody says"
    assert sorted({m.code.code for m in MESSAGES.values() if m.code.code}) == sorted(CODES), "codes with no message"
    built = [str(p.relative_to(ROOT)) for p, t in sources.items()
             if re.search(r"\bDiagnostic\(|\berror\[|\bwarning\[", t)]
    assert built == [], "diagnostics built outside the table"


def test_a_message_takes_exactly_its_fields():
    span = Span("u.azee", 1, 1)
    d = diag.unknown_rule(span, name="frob", hint="did you mean frog?")
    assert (d.code, d.message, d.hint, dict(d.fields)) == ("E101", "unknown rule frob", "did you mean frog?",
                                                           {"name": "frob"})
    with pytest.raises(TypeError):
        diag.unknown_rule(span, nom="frob")
    with pytest.raises(TypeError):
        diag.unknown_rule(span, name="frob", extra=1)
    with pytest.raises(TypeError):   # its hint is in the table
        diag.bad_indentation(span, hint="another")


def test_every_code_is_tested_somewhere():
    tests = "\n".join(p.read_text("utf-8") for p in (ROOT / "tests").glob("test_*.py"))
    untested = {c for c in CODES if c not in CASES and not re.search(rf"\b{c}\b", tests.replace(
        "test_diagnostics.py", ""))}
    assert untested == set(), f"codes no test mentions: {sorted(untested)}"


@pytest.mark.parametrize("code", sorted(CASES))
def test_each_code_as_json(tmp_path, monkeypatch, code):
    """--diagnostics json: the same diagnostics and exit code as the text, one JSON object a line."""
    args, src, where = _case(tmp_path, monkeypatch, code)
    status, text = cli(*args)
    json_status, lines = cli(*args, "--diagnostics", "json")
    found = [json.loads(line) for line in lines.splitlines()]
    assert json_status == status and found, lines
    assert [d["code"] for d in found] == [m["code"] for m in LINE.finditer(text)], (text, lines)
    first = next(d for d in found if d["code"] == code)
    assert set(first) == {"code", "severity", "message", "hint", "span", "secondary", "notes", "fields"}
    assert first["severity"] == ("error" if code[0] == "E" else "warning")
    assert f"{first['severity']}[{code}]: {first['message']}" in text
    assert first["hint"] is None or f"  = hint: {first['hint']}" in text
    if where is not None:
        assert f"{first['span']['line']}:{first['span']['col']}" == where, first


def test_a_duplicate_argument_shows_where_it_was_first_given(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text("big-threatening(sig: hot(), sig: hot())\n")
    status, text = cli("check", src)
    assert status == 1
    assert text.splitlines()[1:] == ["   1 | big-threatening(sig: hot(), sig: hot())",
                                     "     |                             ^^^^^^^^^^",
                                     "     |                 ---------- first given here"], text
    status, lines = cli("check", src, "--diagnostics", "json")
    (found,) = [json.loads(line) for line in lines.splitlines()]
    assert status == 1 and found["secondary"] == [
        {"label": "first given here", "span": {"file": str(src), "line": 1, "col": 17, "end_line": 1, "end_col": 27}}]
    assert found["span"] == {"file": str(src), "line": 1, "col": 29, "end_line": 1, "end_col": 39}
    assert found["fields"] == {"arg": "sig", "rule": "big-threatening"}


def test_a_first_occurrence_on_an_earlier_line_is_quoted_before(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text("info-about(\n  topic: hier(),\n  info: paris(),\n  topic: 3)\n")
    status, text = cli("check", src)
    assert status == 1 and text.splitlines()[1:5] == [
        "   2 |   topic: hier(),", "     |   ------------- first given here",
        "   4 |   topic: 3)", "     |   ^^^^^^^^"], text


def test_w302_target_weight_passes_one(tmp_path):
    sys.path.insert(0, str(ROOT / "tests" / "avatars"))
    import builders
    avatar = builders.arkit_multimesh(tmp_path / "a.glb")
    src = tmp_path / "u.azee"
    src.write_text("key(1, cstr(morph('AU12, 1), morph('AU13, 1)))\n")
    status, stderr = cli("compile", src, "-o", tmp_path / "u.glb", "--avatar", avatar)
    assert status == 0 and "warning[W302]" in stderr, stderr


@pytest.mark.parametrize("source, caret", [
    ("info-about(topic: hier(), info: paris(), topic: with-surprise(neige()))\n",
     " " * 41 + "^" * len("topic: with-surprise(neige())")),
    ("info-about(\n  topic: hier(),\n  info: paris(\n  ),\n  topic: 3)\n", "  " + "^" * len("topic: 3")),
])
def test_a_named_argument_is_underlined_whole(tmp_path, source, caret):
    """The caret under a named argument runs to the end of its value, a call's ")" included."""
    src = tmp_path / "u.azee"
    src.write_text(source)
    status, stderr = cli("check", src)
    assert status == 1 and "error[E110]" in stderr
    underline = [line.split("|", 1)[1][1:] for line in stderr.splitlines() if "^" in line]
    assert underline == [caret], stderr


def test_json_names_where_the_rule_is_defined_and_the_text_stays_as_it_was(tmp_path):
    rules = tmp_path / "r.azee"
    rules.write_text("wobble\nazop\n 'w\n 'nodefault\n key\n  1\n  cstr\n   morph\n    'AU12\n    ^w\n")
    src = tmp_path / "u.azee"
    src.write_text("wobble(v: 1)\n")
    status, text = cli("check", src, "--rules", rules)
    assert status == 1 and "defined here" not in text and "error[E103]" in text
    status, lines = cli("check", src, "--rules", rules, "--diagnostics", "json")
    found = [json.loads(line) for line in lines.splitlines()]
    e103 = next(d for d in found if d["code"] == "E103")
    assert [(s["label"], s["span"]["file"], s["span"]["line"]) for s in e103["secondary"]] == [
        ("defined here", str(rules), 1)], e103
