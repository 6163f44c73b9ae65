"""Output safety, input limits, hostile glTF avatars and byte-identical output.

The full-size limit runs (10 MB, 100,000 utterances) are slow; they run with
AZEEC_FULL_LIMITS=1 (`make fuzz` sets it). The default suite uses modest sizes.
"""
from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from azeec.gltf.avatar import builtin_avatar_bytes, load_avatar
from conftest import cli
from azeec.base.diagnostics import CompileError
from azeec.gltf.container import uri_problem

ROOT = Path(__file__).resolve().parent.parent
FULL = bool(os.environ.get("AZEEC_FULL_LIMITS"))
SOURCE = "big-threatening(hot())\n"




def listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


# -- output safety -------------------------------------------------------------
def test_error_leaves_no_output_and_no_temp_file(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text("big-threatning(hot())\n")
    assert cli("compile", src, "-o", tmp_path / "u.glb")[0] == 1
    assert listing(tmp_path) == ["u.azee"]


def test_error_leaves_an_existing_output_untouched(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text("big-threatening(\n")
    out = tmp_path / "u.glb"
    out.write_bytes(b"precious")
    assert cli("compile", src, "-o", out)[0] == 1
    assert out.read_bytes() == b"precious" and listing(tmp_path) == ["u.azee", "u.glb"]


def test_error_found_at_export_leaves_an_existing_output_untouched(tmp_path):
    """The avatar is only read at export, after parse/resolve/schedule succeeded."""
    src = tmp_path / "u.azee"
    src.write_text(SOURCE)
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"glTF\x02\x00\x00\x00\xff\x00\x00\x00")
    out = tmp_path / "u.glb"
    out.write_bytes(b"precious")
    status, stderr = cli("compile", src, "-o", out, "--avatar", bad)
    assert status == 1 and "E503" in stderr
    assert out.read_bytes() == b"precious" and listing(tmp_path) == ["bad.glb", "u.azee", "u.glb"]


def test_failure_while_writing_removes_the_temp_file(tmp_path, monkeypatch):
    src = tmp_path / "u.azee"
    src.write_text(SOURCE)
    out = tmp_path / "u.glb"
    out.write_bytes(b"precious")

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(os, "fsync", full_disk)
    status, stderr = cli("compile", src, "-o", out)
    assert status == 3 and f"error[E304]: cannot write {out}: No space left on device" in stderr
    assert out.read_bytes() == b"precious" and listing(tmp_path) == ["u.azee", "u.glb"]


@pytest.mark.parametrize("which", ["source", "lexicon", "rules", "avatar"])
def test_refuses_to_write_over_any_input(tmp_path, which):
    src = tmp_path / "u.azee"
    src.write_text(SOURCE)
    lexicon, rules, avatar = tmp_path / "l.toml", tmp_path / "r.azee", tmp_path / "a.glb"
    lexicon.write_text("[signs]\nmaison = 1\n")
    rules.write_text("")
    avatar.write_bytes(builtin_avatar_bytes())
    target = {"source": src, "lexicon": lexicon, "rules": rules, "avatar": avatar}[which]
    before = target.read_bytes()
    status, stderr = cli("compile", src, "--lexicon", lexicon, "--rules", rules, "--avatar", avatar, "-o", target)
    assert status == 2 and "error[E303]" in stderr
    assert target.read_bytes() == before


def test_refuses_to_write_over_an_input_through_another_path(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text(SOURCE)
    (tmp_path / "link.glb").symlink_to(src)
    status, stderr = cli("compile", src, "-o", tmp_path / "sub" / ".." / "link.glb")
    assert status == 2 and "E303" in stderr and src.read_text() == SOURCE


def test_output_folder_not_writable_exits_3(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text(SOURCE)
    (tmp_path / "file").write_text("x")
    status, stderr = cli("compile", src, "-o", tmp_path / "file" / "u.glb")
    assert status == 3 and f"error[E304]: cannot write {tmp_path / 'file' / 'u.glb'}" in stderr
    if os.geteuid() != 0:   # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            assert cli("compile", src, "-o", ro / "u.glb")[0] == 3
            assert listing(ro) == []
        finally:
            ro.chmod(0o700)


# -- limits --------------------------------------------------------------------
def test_nesting_at_the_limit_compiles_and_beyond_is_e007(tmp_path):
    from azeec.base.limits import MAX_NESTING
    src = tmp_path / "deep.azee"
    n = MAX_NESTING - 1    # sync levels + the sign = MAX_NESTING levels
    src.write_text("sync('A, " * n + "hot()" + ")" * n + "\n")
    started = time.time()
    status, stderr = cli("compile", src, "-o", tmp_path / "deep.glb")
    assert status == 0, stderr[:2000]
    assert time.time() - started < 60
    src.write_text("sync('A, " * (n + 1) + "hot()" + ")" * (n + 1) + "\n")
    status, stderr = cli("check", src)
    assert status == 1 and "error[E007]" in stderr and "Traceback" not in stderr


def test_deep_rule_nesting_ends_in_a_diagnostic_not_a_traceback(tmp_path):
    src = tmp_path / "deep.azee"
    src.write_text("a(" * 10_000 + "hot()" + ")" * 10_000 + "\n")
    status, stderr = cli("check", src)
    assert status == 1 and "Traceback" not in stderr and "error[E" in stderr


def test_deep_vertical_nesting(tmp_path):
    depth = 10_001 if FULL else 2_000
    src = tmp_path / "deep.azee"
    # sync / 'A / sync / 'A ... / :hot, one space more per line (a 10,001-deep file is 50 MB: E008)
    src.write_text("".join(" " * i + ("sync\n" if i % 2 == 0 else "'A\n") for i in range(depth)) + " " * depth + ":hot\n")
    status, stderr = cli("check", src, "--notation", "vertical")
    assert status in (0, 1) and "Traceback" not in stderr and "internal error" not in stderr
    if status == 1:
        assert "error[E" in stderr


@pytest.mark.skipif(not FULL, reason="full-size limit run: AZEEC_FULL_LIMITS=1 (make fuzz)")
def test_ten_megabytes_and_a_hundred_thousand_utterances(tmp_path):
    from azeec.base.limits import MAX_FILE_BYTES
    src = tmp_path / "big.azee"
    line = "big-threatening(hot())\n"
    src.write_text(line * 100_000)
    started = time.time()
    status, stderr = cli("compile", src, "-o", tmp_path / "big.glb")
    print(f"\n100,000 utterances: exit {status} in {time.time() - started:.1f} s")
    assert status in (0, 1) and "Traceback" not in stderr
    src.write_text("hot()\n" * (MAX_FILE_BYTES // 6))
    started = time.time()
    status, stderr = cli("check", src)
    print(f"10 MB: exit {status} in {time.time() - started:.1f} s")
    assert status in (0, 1) and "Traceback" not in stderr


def test_a_thousand_utterances_compile(tmp_path):
    src = tmp_path / "many.azee"
    src.write_text(SOURCE * 1000)
    status, stderr = cli("compile", src, "-o", tmp_path / "many.glb", "-q")
    assert status == 0, stderr[:2000]


# -- hostile glTF avatars ------------------------------------------------------
def _glb(doc: dict, blob: bytes = b"", declared: int | None = None) -> bytes:
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text
    if blob:
        blob += b"\0" * (-len(blob) % 4)
        body += struct.pack("<II", len(blob), 0x004E4942) + blob
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body) if declared is None else declared) + body


ASSET = {"version": "2.0"}
HOSTILE = {
    "header longer than file": (_glb({"asset": ASSET}, declared=10_000), "E503"),
    "header shorter than file": (_glb({"asset": ASSET}, b"\0" * 16)[:-4] + b"\0" * 4 + b"junk", "E503"),
    "truncated header": (b"glTF\x02\x00", "E503"),
    "chunk longer than file": (b"glTF" + struct.pack("<II", 2, 28) + struct.pack("<II", 500, 0x4E4F534A)
                               + b"{}      ", "E503"),
    "json does not parse": (_glb({"asset": ASSET})[:20] + b"{not json   ", "E50"),
    "buffer longer than chunk": (_glb({"asset": ASSET, "buffers": [{"byteLength": 4096}]}, b"\0" * 16), "E50"),
    "bufferView past buffer": (_glb({"asset": ASSET, "buffers": [{"byteLength": 16}],
                                     "bufferViews": [{"buffer": 0, "byteOffset": 8, "byteLength": 16}]},
                                    b"\0" * 16), "E504"),
    "bufferView names no buffer": (_glb({"asset": ASSET, "buffers": [{"byteLength": 16}],
                                         "bufferViews": [{"buffer": 7, "byteLength": 4}]}, b"\0" * 16), "E50"),
    "accessor past bufferView": (_glb({"asset": ASSET, "buffers": [{"byteLength": 16}],
                                       "bufferViews": [{"buffer": 0, "byteLength": 16}],
                                       "accessors": [{"bufferView": 0, "componentType": 5126, "count": 100,
                                                      "type": "VEC3"}]}, b"\0" * 16), "E504"),
    "sparse past bufferView": (_glb({"asset": ASSET, "buffers": [{"byteLength": 16}],
                                     "bufferViews": [{"buffer": 0, "byteLength": 16}],
                                     "accessors": [{"componentType": 5126, "count": 100, "type": "SCALAR",
                                                    "sparse": {"count": 50,
                                                               "indices": {"bufferView": 0, "componentType": 5125},
                                                               "values": {"bufferView": 0}}}]}, b"\0" * 16), "E504"),
    "strings where numbers belong": (_glb({"asset": ASSET, "buffers": [{"byteLength": "x"}],
                                           "bufferViews": [{"buffer": "0", "byteLength": [1]}]}, b"\0" * 16), "E50"),
    "absolute uri": (_glb({"asset": ASSET, "buffers": [{"uri": "/etc/passwd", "byteLength": 4}]}), "E502"),
    "parent uri": (_glb({"asset": ASSET, "buffers": [{"uri": "../x.bin", "byteLength": 4}]}), "E502"),
    "http uri": (_glb({"asset": ASSET, "images": [{"uri": "https://example.com/x.png"}]}), "E502"),
    "file uri": (_glb({"asset": ASSET, "images": [{"uri": "file:///etc/passwd"}]}), "E502"),
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_hostile_avatars_are_refused_with_a_diagnostic(tmp_path, name):
    raw, code = HOSTILE[name]
    path = tmp_path / "hostile.glb"
    path.write_bytes(raw)
    with pytest.raises(CompileError) as info:
        load_avatar(path)
    assert info.value.diagnostics[0].code.startswith(code), info.value.diagnostics
    src = tmp_path / "u.azee"
    src.write_text(SOURCE)
    status, stderr = cli("compile", src, "--avatar", path, "-o", tmp_path / "u.glb")
    assert status == 1 and "Traceback" not in stderr and not (tmp_path / "u.glb").exists()


def test_gltf_with_external_bin_inside_its_folder_is_accepted(tmp_path):
    (tmp_path / "a.bin").write_bytes(b"\0" * 16)
    (tmp_path / "a.gltf").write_text(json.dumps({"asset": ASSET, "buffers": [{"uri": "a.bin", "byteLength": 16}],
                                                 "bufferViews": [{"buffer": 0, "byteLength": 16}]}))
    avatar = load_avatar(tmp_path / "a.gltf")
    assert len(avatar.blob) >= 16


@pytest.mark.parametrize("uri,ok", [("a.bin", True), ("sub/a.bin", True), ("sub/../a.bin", True),
                                    ("data:application/octet-stream;base64,AAAA", True), ("../a.bin", False),
                                    ("sub/../../a.bin", False), ("/a.bin", False), ("C:/a.bin", False),
                                    ("c:\\a.bin", False), ("http://x/a.bin", False), ("%2e%2e/a.bin", False),
                                    ("file:a.bin", False), (3, False)])
def test_uri_policy(uri, ok):
    assert (uri_problem(uri) is None) is ok


# -- determinism ---------------------------------------------------------------
def test_same_input_gives_identical_bytes_across_processes(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text(SOURCE + "no-worries(hot())\n")
    outputs = []
    for seed in ("0", "12345"):
        out = tmp_path / f"u{seed}.glb"
        env = dict(os.environ, PYTHONHASHSEED=seed, TZ="UTC" if seed == "0" else "Asia/Kolkata")
        done = subprocess.run([sys.executable, "-m", "azeec", "compile", str(src), "-o", str(out)], env=env,
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        outputs.append(out.read_bytes())
    assert outputs[0] == outputs[1]


def test_output_holds_no_timestamp(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text(SOURCE)
    out = tmp_path / "u.glb"
    assert cli("compile", src, "-o", out)[0] == 0
    data = out.read_bytes()
    text = data[20:20 + struct.unpack_from("<I", data, 12)[0]].decode()
    import re
    assert not re.search(r"(19|20)\d\d-\d\d-\d\d|\d\d:\d\d:\d\d", text), "a date or time in the JSON"
    time.sleep(1.1)
    assert cli("compile", src, "-o", out)[0] == 0
    assert out.read_bytes() == data


def test_glb_and_score_are_written_together_or_not_at_all(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text(SOURCE)
    out = tmp_path / "u.glb"
    blocked = tmp_path / "no-such-folder" / "deeper" / "score.json"
    code, err = cli("compile", src, "-o", out, "--emit-score", blocked)
    assert code == 3 and "E304" in err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["u.azee"]
    code, _ = cli("compile", src, "-o", out, "--emit-score", tmp_path / "score.json")
    assert code == 0 and out.exists() and (tmp_path / "score.json").exists()
