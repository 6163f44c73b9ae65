"""Hostile input, round two (issue 19): what is at the output path, inputs that must not
be overwritten, non-finite numbers, races, signals, small inputs with huge costs,
external structures of the wrong type, and what reaches the terminal.

Cases that need root (device nodes) run in a private mount namespace (`unshare -m`,
a tmpfs, mknod), so nothing outside the test is touched; they are skipped otherwise.
"""
from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from conftest import cli

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests" / "avatars"))
import builders  # noqa: E402
SOURCE = "big-threatening(hot())\n"


def listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def source(tmp_path: Path, text: str = SOURCE, name: str = "u.azee") -> Path:
    src = tmp_path / name
    src.write_text(text)
    return src


def privileged(script: str, tmp_path: Path) -> subprocess.CompletedProcess:
    """Run a shell script as root in a private mount namespace, with $D a fresh tmpfs."""
    if os.geteuid() != 0:
        pytest.skip("device nodes need root (mknod); run the suite as root to cover them")
    if shutil.which("unshare") is None:
        pytest.skip("needs util-linux unshare for a private mount namespace")
    probe = subprocess.run(["unshare", "-m", "true"], capture_output=True)
    if probe.returncode != 0:
        pytest.skip(f"cannot make a mount namespace here: {probe.stderr.decode().strip()}")
    mount = tmp_path / "ns"
    mount.mkdir()
    body = f"set -e\nmount -t tmpfs -o mode=0755 azeec-test {mount}\nD={mount}\n" + script
    return subprocess.run(["unshare", "-m", "sh", "-c", body], capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, AZEEC="{} -m azeec".format(sys.executable)))


# -- 1. what is at the output path ---------------------------------------------
def test_a_device_output_is_written_in_place_never_replaced(tmp_path):
    src = source(tmp_path)
    done = privileged(f"""
mknod $D/null c 1 3
mknod $D/full c 1 7
ln -s $D/null $D/link
$AZEEC compile {src} -o $D/null; echo "null exit $?"
$AZEEC compile {src} -o $D/link; echo "link exit $?"
set +e
$AZEEC compile {src} -o $D/full 2>$D/err; echo "full exit $?"
cat $D/err
stat -c '%n %F' $D/null $D/full
readlink $D/link
ls -a $D
""", tmp_path)
    out = done.stdout
    assert done.returncode == 0, done.stderr
    assert "null exit 0" in out and "link exit 0" in out
    assert "full exit 3" in out and f"error[E304]: cannot write {tmp_path}/ns/full" in out
    assert f"{tmp_path}/ns/null character special file" in out
    assert f"{tmp_path}/ns/full character special file" in out
    assert f"{tmp_path}/ns/null\n" in out       # the link still names the device
    assert ".tmp" not in out                      # no temporary file left in the folder


def test_a_fifo_output_is_written_in_place_or_refused_when_nobody_reads(tmp_path):
    src = source(tmp_path)
    fifo = tmp_path / "pipe.glb"
    os.mkfifo(fifo)
    status, stderr = cli("compile", src, "-o", fifo)
    assert status == 3 and f"error[E304]: cannot write {fifo}: nobody reads it" in stderr
    got = bytearray()

    def reader():
        with open(fifo, "rb") as handle:
            got.extend(handle.read())
    thread = threading.Thread(target=reader)
    thread.start()
    try:
        for _ in range(100):   # the reader opens the FIFO: then a writer can open it without blocking
            status, stderr = cli("compile", src, "-o", fifo)
            if status == 0:
                break
            threading.Event().wait(0.05)
    finally:
        if thread.is_alive():   # a reader still waiting for a writer: release it (never block here)
            try:
                os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
            except OSError:     # ENXIO: it finished meanwhile
                pass
        thread.join()
    assert status == 0, stderr
    assert bytes(got[:4]) == b"glTF" and len(got) > 1000
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert listing(tmp_path) == ["pipe.glb", "u.azee"]


def test_an_existing_output_keeps_its_mode_and_a_new_one_follows_the_umask(tmp_path):
    src = source(tmp_path)
    kept = tmp_path / "kept.glb"
    kept.write_bytes(b"old")
    kept.chmod(0o640)
    assert cli("compile", src, "-o", kept)[0] == 0
    assert stat.S_IMODE(kept.stat().st_mode) == 0o640 and kept.read_bytes()[:4] == b"glTF"
    old = os.umask(0o077)
    try:
        assert cli("compile", src, "-o", tmp_path / "private.glb")[0] == 0
        os.umask(0o002)
        assert cli("compile", src, "-o", tmp_path / "shared.glb")[0] == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "private.glb").stat().st_mode) == 0o600
    assert stat.S_IMODE((tmp_path / "shared.glb").stat().st_mode) == 0o664


def test_output_into_a_new_folder_never_makes_a_file_named_like_the_folder(tmp_path):
    src = source(tmp_path)
    status, stderr = cli("compile", src, "-o", f"{tmp_path / 'newdir'}/")
    # azeec creates no folder (issue 13): E304 names the missing folder, and no file appears
    assert status == 3 and f"the folder {tmp_path / 'newdir'}/ does not exist" in stderr, stderr
    assert not (tmp_path / "newdir").exists()
    (tmp_path / "newdir").mkdir()
    status, stderr = cli("compile", src, "-o", f"{tmp_path / 'newdir'}/")
    assert status == 0, stderr
    assert listing(tmp_path / "newdir") == ["u.glb"]


def test_a_255_byte_output_name_works(tmp_path):
    src = source(tmp_path)
    for length in (250, 255):
        out = tmp_path / ("a" * (length - 4) + ".glb")
        status, stderr = cli("compile", src, "-o", out)
        assert status == 0, stderr
        assert out.read_bytes()[:4] == b"glTF"
    assert len(listing(tmp_path)) == 3


def test_e304_names_the_output_not_the_temporary_file(tmp_path):
    src = source(tmp_path)
    # --emit-score into a folder writes <input name>.score.json there (issue 13); here that
    # name is taken by a folder, which the score cannot replace
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "u.score.json").mkdir()
    (tmp_path / "taken" / "u.score.json" / "inside").write_text("x")
    status, stderr = cli("compile", src, "-o", tmp_path / "u.glb", "--emit-score", tmp_path / "taken")
    assert status == 3, stderr
    assert f"error[E304]: cannot write {tmp_path / 'taken' / 'u.score.json'}: it is a folder" in stderr, stderr
    assert ".tmp" not in stderr and listing(tmp_path) == ["taken", "u.azee"]


# -- 2. every file a compile reads is an input --------------------------------
@pytest.mark.parametrize("victim", ["avatar.bin", "textures/skin.png"])
@pytest.mark.parametrize("flag", ["-o", "--emit-score"])
def test_a_gltf_avatars_buffers_and_images_are_inputs(tmp_path, victim, flag):
    avatar = builders.gltf_with_bin(tmp_path / "avatar")
    src = source(tmp_path)
    target = tmp_path / "avatar" / victim
    before = target.read_bytes()
    outputs = ["-o", target] if flag == "-o" else ["-o", tmp_path / "u.glb", "--emit-score", target]
    status, stderr = cli("compile", src, "--avatar", avatar, *outputs)
    assert status == 2 and f"error[E303]: refusing to write over an input file: {target}" in stderr, stderr
    assert target.read_bytes() == before and not (tmp_path / "u.glb").exists()
    status, stderr = cli("compile", src, "--avatar", avatar, "-o", tmp_path / "u.glb")   # and it still works
    assert status == 0, stderr


def test_score_and_glb_to_one_file_is_refused(tmp_path):
    src = source(tmp_path)
    out = tmp_path / "u.glb"
    out.write_bytes(b"precious")
    for score in (out, tmp_path / "sub" / ".." / "u.glb"):
        status, stderr = cli("compile", src, "-o", out, "--emit-score", score)
        assert status == 2 and "error[E303]: refusing to write two outputs to one file" in stderr, stderr
        assert out.read_bytes() == b"precious"


def test_score_into_a_folder_fails_before_the_glb_is_touched(tmp_path):
    src = source(tmp_path)
    out = tmp_path / "u.glb"
    out.write_bytes(b"precious")
    (tmp_path / "scores" / "u.score.json").mkdir(parents=True)    # the name the score would take
    (tmp_path / "scores" / "u.score.json" / "inside").write_text("x")
    status, stderr = cli("compile", src, "-o", out, "--emit-score", tmp_path / "scores")
    assert status == 3 and "error[E304]" in stderr, stderr
    assert out.read_bytes() == b"precious" and listing(tmp_path) == ["scores", "u.azee", "u.glb"]
    assert listing(tmp_path / "scores") == ["u.score.json"]


def test_output_into_azeecs_own_installed_data_is_refused(tmp_path):
    from azeec.base.resources import PACKAGE
    src = source(tmp_path)
    shipped = PACKAGE / "avatars" / "makehuman-bust.glb"
    before = shipped.read_bytes()
    status, stderr = cli("compile", src, "-o", shipped)
    assert status == 2 and "error[E303]: refusing to write into azeec's own installed files" in stderr
    assert shipped.read_bytes() == before
    new = PACKAGE / "templates" / "new.glb"
    status, stderr = cli("compile", src, "-o", new)
    assert status == 2 and "E303" in stderr and not new.exists()


# -- 4. no check-then-open: a buffer is opened once, links are not followed ---
def test_a_buffer_swapped_for_a_link_is_never_followed(tmp_path):
    """The race of issue 19 (swap a .gltf buffer for a symbolic link between the check
    and the open), run deterministically: whatever is at the name when azeec opens it
    is what it checks and reads, and a link there is refused."""
    avatar = builders.gltf_with_bin(tmp_path / "avatar")
    secret = tmp_path / "secret.bin"
    secret.write_bytes((tmp_path / "avatar" / "avatar.bin").read_bytes()[::-1])
    src = source(tmp_path)
    (tmp_path / "avatar" / "avatar.bin").unlink()
    (tmp_path / "avatar" / "avatar.bin").symlink_to(secret)
    status, stderr = cli("compile", src, "--avatar", avatar, "-o", tmp_path / "u.glb")
    assert status == 1 and "error[E502]" in stderr and "symbolic link" in stderr, stderr
    assert not (tmp_path / "u.glb").exists()
    (tmp_path / "avatar" / "textures").rename(tmp_path / "real-textures")
    (tmp_path / "avatar" / "textures").symlink_to(tmp_path / "real-textures")
    (tmp_path / "avatar" / "avatar.bin").unlink()
    (tmp_path / "avatar" / "avatar.bin").write_bytes(secret.read_bytes()[::-1])
    status, stderr = cli("compile", src, "--avatar", avatar, "-o", tmp_path / "u.glb")
    assert status == 1 and "error[E502]" in stderr and "symbolic link" in stderr, stderr


def test_a_buffer_race_loop_never_embeds_an_outside_file(tmp_path):
    """A thread swaps the buffer for a link to an outside file and back, as fast as it
    can, while azeec compiles: every compile either refuses or embeds the real buffer."""
    from azeec.dev.inspect import read_glb
    avatar = builders.gltf_with_bin(tmp_path / "avatar")
    real = tmp_path / "avatar" / "avatar.bin"
    good = real.read_bytes()
    outside = tmp_path / "outside.bin"
    outside.write_bytes(b"\xAB" * len(good))
    spare, link = tmp_path / "avatar" / "spare.bin", tmp_path / "avatar" / "link.bin"
    spare.write_bytes(good)
    link.symlink_to(outside)
    src = source(tmp_path)
    stop = threading.Event()

    def swap():
        while not stop.is_set():
            os.replace(link, real)             # the name is now a link outside
            os.symlink(outside, link)
            os.replace(spare, real)            # and the real buffer again
            spare.write_bytes(good)
    thread = threading.Thread(target=swap)
    thread.start()
    outcomes = {0: 0, 1: 0}
    try:
        for i in range(20):
            out = tmp_path / f"u{i}.glb"
            status, stderr = cli("compile", src, "--avatar", avatar, "-o", out)
            assert status in (0, 1), stderr
            outcomes[status] += 1
            if status == 0:
                assert b"\xAB" * 64 not in read_glb(out.read_bytes())[1]
    finally:
        stop.set()
        thread.join()
    assert sum(outcomes.values()) == 20


# -- 6. (inputs) a FIFO as any input is refused at once, never waited for ------
@pytest.mark.parametrize("which", ["source", "--lexicon", "--rules", "--avatar", "--combine", "--profile-file"])
def test_a_fifo_as_any_input_is_refused_not_waited_for(tmp_path, which):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    src = fifo if which == "source" else source(tmp_path)
    extra = [] if which == "source" else [which, fifo]
    done = subprocess.run([sys.executable, "-m", "azeec", "compile", str(src), *map(str, extra), "-o",
                           str(tmp_path / "u.glb")], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1, done.stderr
    assert "not a regular file" in done.stderr and "Traceback" not in done.stderr


# -- 3. every number in the file is finite, or the input is refused -----------
def glb_with(doc: dict, blob: bytes) -> bytes:
    import json
    import struct
    text = json.dumps(doc).encode()
    text += b" " * (-len(text) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(blob), 0x004E4942) + blob
    return struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body


@pytest.fixture
def arkit_doc(tmp_path):
    """The JSON and the binary chunk of a small multi-mesh ARKit avatar, to break."""
    import json
    import struct
    raw = builders.arkit_multimesh(tmp_path / "base.glb").read_bytes()
    length = struct.unpack_from("<I", raw, 12)[0]
    return json.loads(raw[20:20 + length]), raw[28 + length:]


@pytest.mark.parametrize("option", ["onset", "offset", "period"])
@pytest.mark.parametrize("value", ["1e308", "262145"])
def test_a_huge_key_time_is_refused(tmp_path, option, value):
    src = source(tmp_path, f"key(1, 'motion, 'oscillate, '{option}, {value}, cstr(morph('AU12, .5)))\n")
    status, stderr = cli("compile", src, "-o", tmp_path / "u.glb")
    assert status == 1 and "error[E109]" in stderr and "at most 262144" in stderr, stderr
    assert not (tmp_path / "u.glb").exists()


@pytest.mark.parametrize("gain", ["nan", "inf", "-inf", "1e308", "11"])
def test_a_profile_gain_out_of_range_is_refused(tmp_path, arkit_doc, gain):
    avatar = builders.arkit_multimesh(tmp_path / "a.glb")
    profile = tmp_path / "p.toml"
    profile.write_text(f"[morph]\nAU12 = {{ exact = {{ mouthSmileLeft = {gain} }} }}\n")
    status, stderr = cli("compile", source(tmp_path), "--avatar", avatar, "--profile-file", profile,
                         "-o", tmp_path / "u.glb")
    assert status == 1 and "error[E312]" in stderr and "between -10 and 10" in stderr, stderr
    assert not (tmp_path / "u.glb").exists()


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e400"])
def test_an_avatar_json_with_a_non_finite_number_is_refused(tmp_path, arkit_doc, literal):
    import json
    doc, blob = arkit_doc
    doc["nodes"][0]["extras"] = {"x": 12345.5}
    text = json.dumps(doc).replace("12345.5", literal)
    avatar = tmp_path / "nan.gltf"
    avatar.write_text(text.replace('"buffers": [{', '"buffers": [{"uri": "nan.bin", '))
    (tmp_path / "nan.bin").write_bytes(blob)
    status, stderr = cli("compile", source(tmp_path), "--avatar", avatar, "-o", tmp_path / "u.glb")
    assert status == 1 and "error[E501]" in stderr and literal.strip("-") in stderr, stderr
    assert not (tmp_path / "u.glb").exists()


def test_a_non_finite_weight_never_reaches_the_file():
    """The last net (E118), behind the input checks: export refuses NaN and infinity."""
    import numpy as np
    from azeec.gltf.avatar import load_avatar
    from azeec.base.diagnostics import CompileError
    from azeec.gltf.export import bind, export_glb
    from azeec.pipeline.keys import Keyframes
    avatar = load_avatar()
    for bad in (np.nan, np.inf):
        values = np.array([[0.0, bad, 0.0]])
        keys = Keyframes.from_dense("LINEAR", ("AU12",), np.array([0.0, 1.0, 2.0], dtype=np.float32), values)
        bindings, _ = bind(avatar, keys)
        with pytest.raises(CompileError) as info:
            export_glb(avatar, keys, bindings)
        assert info.value.diagnostics[0].code == "E118"


# -- 7. external structures of the wrong type: a diagnostic, never exit 70 ----
AVATAR_BREAKS = {
    "nodes: [5]": lambda d: d.update(nodes=[5]),
    'mesh: "0"': lambda d: d["nodes"][0].update(mesh="0"),
    "mesh: 99": lambda d: d["nodes"][0].update(mesh=99),
    "mesh: null": lambda d: d["nodes"][0].update(mesh=None),
    "primitives: 7": lambda d: d["meshes"][0].update(primitives=7),
    "primitives: [7]": lambda d: d["meshes"][0].update(primitives=[7]),
    "targets: [3]": lambda d: d["meshes"][0]["primitives"][0].update(targets=[3]),
    "targets: {}": lambda d: d["meshes"][0]["primitives"][0].update(targets={}),
    "extensions: []": lambda d: d.update(extensions=[]),
    "animations: 5": lambda d: d.update(animations=5),
    "animations: null": lambda d: d.update(animations=None),      # found by the long fuzz run
    "accessors: null": lambda d: d.update(accessors=None),
    "nodes: null": lambda d: d.update(nodes=None),
    "animations: [{channels: 1}]": lambda d: d.update(animations=[{"channels": 1}]),
    "bufferViews[0].buffer: null": lambda d: d["bufferViews"][0].update(buffer=None),
    "buffers: {}": lambda d: d.update(buffers={}),
    "scene: 7": lambda d: d.update(scene=7),
    "VRMC_vrm: 5": lambda d: d.update(extensions={"VRMC_vrm": 5}),
    "VRM expressions: []": lambda d: d.update(extensions={"VRMC_vrm": {"expressions": []}}),
    "VRM preset: 5": lambda d: d.update(extensions={"VRMC_vrm": {"expressions": {"preset": 5}}}),
    "VRM binds: x": lambda d: d.update(extensions={"VRMC_vrm": {"expressions": {"preset": {
        "happy": {"morphTargetBinds": "x"}}}}}),
    "VRM bind node: 'a'": lambda d: d.update(extensions={"VRMC_vrm": {"expressions": {"preset": {
        "happy": {"morphTargetBinds": [{"node": "a", "index": 0}]}}}}}),
    "VRM bind weight: 1e308": lambda d: d.update(extensions={"VRMC_vrm": {"expressions": {"preset": {
        "happy": {"morphTargetBinds": [{"node": 0, "index": 0, "weight": 1e308}]}}}}}),
}


@pytest.mark.parametrize("name", sorted(AVATAR_BREAKS))
def test_an_avatar_of_the_wrong_json_types_is_refused(tmp_path, arkit_doc, name):
    doc, blob = arkit_doc
    AVATAR_BREAKS[name](doc)
    avatar = tmp_path / "broken.glb"
    avatar.write_bytes(glb_with(doc, blob))
    for command in (["compile", source(tmp_path), "--avatar", avatar, "-o", tmp_path / "u.glb"],
                    ["avatar-check", avatar]):
        status, stderr = cli(*command)
        assert status == 1 and "error[E505]" in stderr, stderr
    assert not (tmp_path / "u.glb").exists()


def test_a_vrm_bind_to_a_target_that_does_not_exist_is_dropped(tmp_path, arkit_doc):
    doc, blob = arkit_doc
    doc["extensions"] = {"VRMC_vrm": {"expressions": {"preset": {"happy": {"morphTargetBinds": [
        {"node": 0, "index": 9999}]}}}}}
    avatar = tmp_path / "vrm.glb"
    avatar.write_bytes(glb_with(doc, blob))
    status, stderr = cli("compile", source(tmp_path), "--avatar", avatar, "--profile", "vrm", "-o", tmp_path / "u.glb")
    assert status == 0, stderr


@pytest.mark.parametrize("text", ['priority = "high"', "priority = 1e3", "morph = 5", 'kind = "facs"\nsides = 5',
                                  'kind = "facs"\nsides = { L = 5 }', 'kind = "facs"\n[names]\nx = ["a"]',
                                  'kind = "facs"\n[names]\n4 = "Brow"', 'kind = "facs"\n[stand_in]\n4 = "x"',
                                  "vocabulary = 5", "vocabulary = [1]", "name = 5", "extends = 5", "kind = 5",
                                  "[morph]\nAU12 = 5", "[morph]\nAU12 = { exact = 5 }",
                                  "[morph]\nAU12 = [5]", 'separators = ["_"]'])
def test_a_profile_of_the_wrong_toml_types_is_refused(tmp_path, text):
    avatar = builders.arkit_multimesh(tmp_path / "a.glb")
    profile = tmp_path / "p.toml"
    profile.write_text(text + "\n")
    status, stderr = cli("compile", source(tmp_path), "--avatar", avatar, "--profile-file", profile,
                         "-o", tmp_path / "u.glb")
    assert status == 1 and "error[E312]" in stderr, stderr


@pytest.mark.parametrize("fps", ["inf", "nan", "1e9", "-1", "0"])
def test_sample_rates_beyond_the_limit_are_usage_errors(tmp_path, fps):
    status, stderr = cli("compile", source(tmp_path), "--sample", fps, "-o", tmp_path / "u.glb")
    assert status == 2 and "--sample" in stderr


def test_a_folder_or_an_undecodable_name_is_a_diagnostic(tmp_path):
    status, stderr = cli("compile", "/")
    assert status == 1 and "error[E301]: cannot read /: it is a folder" in stderr
    bad = os.fsdecode(b"\xff\xfe")
    status, stderr = cli("compile", source(tmp_path), "--name", bad, "-o", tmp_path / "u.glb")
    assert status == 2 and "--name: expected UTF-8 text" in stderr
    src = source(tmp_path, name=os.fsdecode(b"\xff.azee"))
    status, stderr = cli("compile", src, "--emit-score", tmp_path / "s.json")
    assert status == 0, stderr
    assert (tmp_path / os.fsdecode(b"\xff.glb")).exists() and (tmp_path / "s.json").read_bytes()[:1] == b"{"


def azeec_process(*args, limit_mb: int | None = None, timeout: float = 120, **kwargs) -> subprocess.CompletedProcess:
    """azeec in its own process; `timeout` guards against a hang (a run at the old cost), it times nothing."""
    def limit():
        if limit_mb is not None:
            import resource
            resource.setrlimit(resource.RLIMIT_AS, (limit_mb << 20, limit_mb << 20))
    return subprocess.run([sys.executable, "-m", "azeec", *map(str, args)], preexec_fn=limit, timeout=timeout,
                          capture_output=kwargs.pop("capture_output", not {"stdout", "stderr"} & set(kwargs)), **kwargs)


def test_standard_output_that_cannot_be_written_is_exit_3(tmp_path):
    if not os.path.exists("/dev/full"):
        pytest.skip("needs /dev/full")
    avatar = builders.arkit_multimesh(tmp_path / "a.glb")
    for command in (["avatar-check", avatar, "--json"], ["rules"]):
        with open("/dev/full", "w") as full:
            done = azeec_process(*command, stdout=full, stderr=subprocess.PIPE, text=True)
        assert done.returncode == 3 and "error[E307]: cannot write the standard output" in done.stderr, done.stderr


@pytest.mark.parametrize("limit_mb", [300, 500, 600, 650, 700, 750])
def test_a_tight_address_space_degrades_never_crashes(tmp_path, limit_mb):
    src = source(tmp_path)
    done = azeec_process("compile", src, "-o", tmp_path / "u.glb", limit_mb=limit_mb, text=True)
    assert done.returncode == 0, (done.returncode, done.stderr)
    deep = tmp_path / "deep.gltf"
    deep.write_text('{"asset": {"version": "2.0"}, "x": ' + "[" * 100_000 + "]" * 100_000 + "}")
    done = azeec_process("compile", src, "--avatar", deep, "-o", tmp_path / "v.glb", limit_mb=limit_mb, text=True)
    assert done.returncode == 1 and "error[E501]" in done.stderr and "nests too deeply" in done.stderr, done.stderr


# -- 5. a signal during the write leaves no temporary file ---------------------
SIGNALLED_WRITE = """
import os, signal, sys, time
real_fsync = os.fsync
def fsync_then_signal(fd):       # the signal arrives while the output is half written
    os.kill(os.getpid(), signal.{name})
    time.sleep(10)
    real_fsync(fd)
os.fsync = fsync_then_signal
# as a terminal leaves it: under nohup (or `&`) the signal arrives ignored, and azeec keeps it so
signal.signal(signal.{name}, signal.SIG_DFL)
sys.argv = ["azeec", "compile", {src!r}, "-o", {out!r}, "--emit-score", {score!r}]
from azeec.cli.app import run
run()
"""


@pytest.mark.parametrize("name", ["SIGINT", "SIGTERM", "SIGHUP"])
def test_a_signal_during_the_write_leaves_no_temporary_file(tmp_path, name):
    import signal
    src = source(tmp_path)
    out, score = tmp_path / "u.glb", tmp_path / "u.json"
    script = SIGNALLED_WRITE.format(name=name, src=str(src), out=str(out), score=str(score))
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 128 + getattr(signal, name), (done.returncode, done.stderr)
    assert listing(tmp_path) == ["u.azee"], listing(tmp_path)
    assert "Traceback" not in done.stderr


# -- 6. small inputs that would take gigabytes or forever ---------------------
TRIPLE = "t\nazop\n 'x\n 'nodefault\n :cstr\n  ^x\n  ^x\n  ^x\n"   # a rule applying its argument three times


def test_a_rule_repeating_its_argument_nested_20_deep_is_refused(tmp_path):
    rules = tmp_path / "t.azee"
    rules.write_text(TRIPLE)
    src = source(tmp_path, "t(" * 20 + "cstr(morph('AU12, .05))" + ")" * 20 + "\n")
    done = azeec_process("check", src, "--rules", rules, text=True, limit_mb=1500)
    assert done.returncode == 1 and "error[E116]" in done.stderr and "constraints" in done.stderr, done.stderr


@pytest.mark.parametrize("motion", ["oscillate", "alternate"])
def test_a_long_key_with_a_short_period_is_refused_before_the_work(tmp_path, motion):
    src = source(tmp_path, f"key(200000, 'motion, '{motion}, 'period, .05, cstr(morph('AU12, .5), morph('AU1, .5)))\n")
    done = azeec_process("compile", src, "-o", tmp_path / "u.glb", text=True, limit_mb=1500)
    assert done.returncode == 1 and "error[E116]" in done.stderr and "oscillation" in done.stderr, done.stderr
    src.write_text(f"key(2000, 'motion, '{motion}, 'period, .05, cstr(morph('AU12, .5), morph('AU1, .5)))\n")
    assert cli("compile", src, "-o", tmp_path / "u.glb")[0] == 0     # 80,000 turns: within the budget


def test_four_hundred_overlapping_blocks_under_max(tmp_path):
    """400 AU43 blocks (policy max) all overlapping: every pair once took > 60 s (now ~2 s)."""
    from azeec.dev.inspect import read_glb
    blocks = ", ".join(f"'B{i}, key({10 + i * 0.013:.3f}, cstr(morph('AU43, .{i % 9 + 1})))" for i in range(400))
    src = source(tmp_path, f"sync({blocks})\n")
    done = azeec_process("compile", src, "-o", tmp_path / "u.glb", text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert 1 <= done.stderr.count("warning[W202]") <= 21 and "not shown" in done.stderr
    from azeec.dev.inspect import weight_tracks
    (track,) = weight_tracks(*read_glb((tmp_path / "u.glb").read_bytes()), 0)
    assert track.weights(5.5)["AU43"] == pytest.approx(0.9, abs=1e-6)    # the strongest of the 400 holds


def test_forty_thousand_rule_definitions(tmp_path):
    rules = tmp_path / "many.azee"
    rules.write_text("".join(f"r{i}\nazop\n :hot\n" for i in range(40_000)))
    src = source(tmp_path, "r39999()\n")
    done = azeec_process("check", src, "--rules", rules, text=True, timeout=40)   # was 56 s, now ~5 s
    assert done.returncode == 0, done.stderr[:2000]


def test_two_thousand_utterances_with_the_score(tmp_path):
    import json
    src = source(tmp_path, SOURCE * 2000)
    done = azeec_process("compile", "-q", src, "-o", tmp_path / "u.glb", "--emit-score", tmp_path / "u.json",
                         text=True, timeout=60)   # was 61 s here (133 s on a shared core), now ~12 s
    assert done.returncode == 0, done.stderr
    score = json.loads((tmp_path / "u.json").read_text())
    assert len([b for b in score["blocks"] if b["label"] == "MENACE.FACE"]) == 2000
    keys = score["morphs"]["AU4"]["keys"]
    sources = score["morphs"]["AU4"]["sources"]
    assert len(keys) > 4000 and len(sources) >= 2000
    for k in keys[:300] + keys[-300:]:   # a key's sources: the contributions under way at its time
        listed = set(k["from"])
        assert k["from"] == sorted(listed)
        for i, c in enumerate(sources):
            if i in listed:
                assert c["start"] - 1e-6 <= k["t"] <= c["end"] + 1e-6
            else:
                assert not c["start"] + 1e-6 <= k["t"] <= c["end"] - 1e-6


def test_avatars_and_profiles_have_a_size_limit(tmp_path, monkeypatch):
    import azeec.base.limits
    avatar = builders.gltf_with_bin(tmp_path / "avatar")
    size = avatar.stat().st_size
    monkeypatch.setattr(azeec.base.limits, "MAX_AVATAR_BYTES", size + 100)   # the .gltf fits, its buffer does not
    status, stderr = cli("compile", source(tmp_path), "--avatar", avatar, "-o", tmp_path / "u.glb")
    assert status == 1 and "error[E008]" in stderr and "buffer 0" in stderr, stderr
    monkeypatch.setattr(azeec.base.limits, "MAX_AVATAR_BYTES", size - 1)
    status, stderr = cli("compile", source(tmp_path), "--avatar", avatar, "-o", tmp_path / "u.glb")
    assert status == 1 and "error[E008]" in stderr and "avatar" in stderr, stderr
    profile = tmp_path / "p.toml"
    profile.write_text("# padding\n" * 110_000)     # 1.1 MB
    status, stderr = cli("compile", source(tmp_path), "--profile-file", profile, "-o", tmp_path / "u.glb")
    assert status == 1 and "error[E008]" in stderr and "larger than 1 MB" in stderr, stderr


def test_quoting_an_error_does_not_read_the_file_again(tmp_path, monkeypatch):
    import builtins
    import io
    rules = tmp_path / "r.azee"
    rules.write_text("# a comment\nthing\nazop\n")
    opened = []
    real_os_open, real_open = os.open, builtins.open

    def os_open(path, *args, **kwargs):
        opened.append(str(path))
        return real_os_open(path, *args, **kwargs)

    def py_open(path, *args, **kwargs):
        opened.append(str(path))
        return real_open(path, *args, **kwargs)
    monkeypatch.setattr(os, "open", os_open)
    monkeypatch.setattr(builtins, "open", py_open)
    monkeypatch.setattr(io, "open", py_open)
    status, stderr = cli("check", source(tmp_path), "--rules", rules)
    assert status == 1 and "error[E402]" in stderr and "   3 | azop" in stderr, stderr
    assert opened.count(str(rules)) == 1, opened


# -- 8. terminal safety and the cache ------------------------------------------
def test_control_characters_from_files_and_names_are_escaped(tmp_path):
    src = tmp_path / "evil\nu.azee:1:1: error[E000]: forged\x1b[2J.azee"
    src.write_text("big-threatning(\x1b]0;owned\x07hot())  # \u202e\n")
    done = azeec_process("check", src, text=True)
    assert done.returncode == 1
    assert "\x1b" not in done.stderr and "\x07" not in done.stderr and "\u202e" not in done.stderr
    lines = done.stderr.splitlines()
    assert not any(line.startswith("u.azee:1:1: error[E000]") for line in lines), done.stderr
    assert "evil\\x0au.azee:1:1: error[E000]: forged\\x1b[2J.azee:1:16: error[E001]: unexpected character '\\x1b'" \
        in done.stderr
    quoted = next(line for line in lines if line.startswith("   1 | "))
    assert quoted == "   1 | big-threatning(\\x1b]0;owned\\x07hot())  # \\u202e"
    caret = lines[lines.index(quoted) + 1]
    assert caret.index("^") == quoted.index("\\x1b") and caret.count("^") == 4   # under the escape, whole


def test_an_unwritable_stderr_does_not_fail_a_compile(tmp_path):
    src = source(tmp_path, "big-threatening(gloubiboulga())\n")   # a warning (W101) to print
    if os.path.exists("/dev/full"):
        with open("/dev/full", "w") as full:
            done = azeec_process("compile", src, "-o", tmp_path / "a.glb", stderr=full)
        assert done.returncode == 0 and (tmp_path / "a.glb").exists()
    done = subprocess.run([sys.executable, "-m", "azeec", "compile", str(src), "-o", str(tmp_path / "b.glb")],
                          stderr=subprocess.DEVNULL, stdout=subprocess.PIPE, timeout=120,
                          preexec_fn=lambda: os.close(2))
    assert done.returncode == 0 and (tmp_path / "b.glb").exists() and done.stdout.startswith(b"azeec: wrote ")


def test_the_cache_never_unpickles_what_it_did_not_write(tmp_path):
    import pickle
    cache = tmp_path / "cache"
    env = dict(os.environ, AZEEC_CACHE_DIR=str(cache))
    src = source(tmp_path)
    assert subprocess.run([sys.executable, "-m", "azeec", "compile", str(src), "-o", str(tmp_path / "a.glb")],
                          env=env, timeout=120).returncode == 0
    assert stat.S_IMODE(cache.stat().st_mode) == 0o700
    assert stat.S_IMODE((cache / "key").stat().st_mode) == 0o600
    entries = sorted(cache.glob("*.pickle"))
    assert entries, listing(cache)
    marker = tmp_path / "owned"

    class Planted:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))
    for entry in entries:      # a planted pickle in each entry's place, and one with a forged tag
        entry.write_bytes(pickle.dumps(Planted()))
    entries[0].write_bytes(b"\0" * 32 + pickle.dumps(Planted()))
    done = subprocess.run([sys.executable, "-m", "azeec", "compile", str(src), "-o", str(tmp_path / "b.glb")],
                          env=env, timeout=120, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert not marker.exists()
    assert (tmp_path / "a.glb").read_bytes() == (tmp_path / "b.glb").read_bytes()
    cache.chmod(0o777)         # a folder others can write to is not used at all
    for entry in cache.glob("*.pickle"):
        entry.write_bytes(pickle.dumps(Planted()))
    done = subprocess.run([sys.executable, "-m", "azeec", "compile", str(src), "-o", str(tmp_path / "c.glb")],
                          env=env, timeout=120, capture_output=True, text=True)
    assert done.returncode == 0 and not marker.exists()


# -- 8. the smaller mismatches between the code and the docs -------------------
@pytest.mark.parametrize("raw", [b"\xef\xbb\xbf:big-threatening\n  :hot\n", b":big-threatening\r  :hot\r",
                                 b"\xef\xbb\xbf:big-threatening\r\n  :hot\r\n", b"\xef\xbb\xbfbig-threatening(hot())\r"])
def test_a_byte_order_mark_and_lone_carriage_returns_are_accepted(tmp_path, raw):
    src = tmp_path / "u.azee"
    src.write_bytes(raw)
    status, stderr = cli("compile", src, "-o", tmp_path / "u.glb")
    assert status == 0, stderr
    plain = tmp_path / "plain.azee"
    plain.write_text(":big-threatening\n  :hot\n")
    assert cli("compile", plain, "-o", tmp_path / "plain.glb")[0] == 0
    assert (tmp_path / "u.glb").read_bytes() == (tmp_path / "plain.glb").read_bytes()


def test_a_rule_reaching_itself_through_a_parameter_default_is_e107(tmp_path):
    rules = tmp_path / "r.azee"
    rules.write_text("loop\nazop\n 'a\n :loop\n ^a\n")
    status, stderr = cli("check", source(tmp_path, "loop()\n"), "--rules", rules)
    assert status == 1 and "error[E107]" in stderr and "loop -> loop" in stderr, stderr


@pytest.mark.parametrize("name", ["sync", "key", "cstr", "morph", "nothing", "place", "orient", "look-at"])
def test_a_rule_named_like_an_operator_is_e402(tmp_path, name):
    rules = tmp_path / "r.azee"
    rules.write_text(f"{name}\nazop\n :hot\n")
    status, stderr = cli("check", source(tmp_path), "--rules", rules)
    assert status == 1 and f"error[E402]: {name} is a native operator and cannot be redefined" in stderr, stderr


def test_a_toml_syntax_error_in_combine_is_e404(tmp_path):
    combine = tmp_path / "c.toml"
    combine.write_text("[[[\n")
    status, stderr = cli("compile", source(tmp_path), "--combine", combine, "-o", tmp_path / "u.glb")
    assert status == 1 and f"{combine}:1:3: error[E404]: malformed TOML" in stderr, stderr


def test_sampling_has_a_budget_counted_before_the_work(tmp_path):
    src = source(tmp_path, "key(262000, cstr(morph('AU12, .5)))\n")
    done = azeec_process("compile", src, "--sample", "1000", "-o", tmp_path / "u.glb", text=True, limit_mb=1500)
    assert done.returncode == 1 and "error[E116]" in done.stderr and "samples" in done.stderr, done.stderr
    src.write_text("key(100, cstr(morph('AU12, .5)))\n")
    assert cli("compile", src, "--sample", "1000", "-o", tmp_path / "u.glb")[0] == 0


def test_a_profile_at_its_size_limit_is_read_in_linear_time(tmp_path):
    """A 1 MB profile naming 60,000 targets (a list searched per name once took 136 s)."""
    avatar = builders.arkit_multimesh(tmp_path / "a.glb")
    profile = tmp_path / "p.toml"
    profile.write_text("vocabulary = [\n" + "".join(f'"target{i:07d}",\n' for i in range(60_000)) + "]\n")
    assert 1_000_000 < profile.stat().st_size < 1024 * 1024
    done = azeec_process("compile", source(tmp_path), "--avatar", avatar, "--profile-file", profile, "-o",
                         tmp_path / "u.glb", text=True, timeout=60)
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("fps", [30.0, 24.0, 120.0])
def test_the_sampling_budget_counts_the_samples_the_tracks_hold(fps):
    """E116's count for --sample is the frames where each morph is under way, from the
    curves' spans alone: within a frame per stretch of what the tracks evaluate, and never
    under it for a corrective (its bound is its scarcest factor)."""
    import numpy as np

    from azeec.compiler import compile_source
    from azeec.pipeline.corrective import CorrectiveCurve
    text = "".join(f"{rule}(hot())\n" for rule in ("big-threatening", "no-worries", "with-worry", "closer-look") * 5)
    timeline = compile_source(text, "budget.azee", export=False, keys=False).timeline
    frames = np.arange(int(np.floor(timeline.duration * fps + 1e-9)) + 1) / fps
    frames = frames.astype(np.float32).astype(np.float64)
    compared = 0
    for morph, curve in timeline.curves.items():
        held, counted = len(curve.support_at(frames)), curve.frames_under_way(fps)
        if isinstance(curve, CorrectiveCurve):
            assert counted >= held, morph
        else:
            assert abs(counted - held) <= len(curve._stretches[0]), (morph, counted, held)
        compared += held > 0
    assert compared >= 10
    assert sum(c.frames_under_way(fps) for c in timeline.curves.values()) < (timeline.duration * fps) * len(timeline.curves) / 3
