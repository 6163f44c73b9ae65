"""Many files in one run (issue 17): `azeec compile A B ... -d OUT -j N`, `azeec check A B ...`,
and the Make dependency files (`--depfile`, `-MD`). Every test runs azeec as a user does, in a
process of its own, and compares what it wrote with what single compiles write."""
from __future__ import annotations

import json
import os
import pty
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT, run_cli

sys.path.insert(0, str(ROOT / "tests" / "avatars"))
import builders  # noqa: E402

EXAMPLES = ["peacefully", "with-worry", "big-threatening", "multi-two-utterances", "closer-look"]
BAD = "# a typo on line 2\nbig-threatening(hot(),, )\n"
SUMMARY = re.compile(r"^azeec: (\d+) files: (\d+) (compiled|checked), (\d+) failed, (\d+) warnings?; "
                     r"[\d.]+ s, [\d.]+ files/s$", re.M)
RULES = "# a rule of the user's\nmy-worry\nazop\n 'sig\n 'nodefault\n with-worry\n  'sig\n  ^sig\n"


def corpus(folder: Path, names=EXAMPLES) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in names:
        shutil.copy(ROOT / "examples" / f"{name}.azee", folder / f"{name}.azee")
        paths.append(folder / f"{name}.azee")
    return paths


def summary(stdout: str) -> tuple[int, int, int, int]:
    found = SUMMARY.findall(stdout)
    assert len(found) == 1, stdout
    files, ok, _, failed, warnings = found[0]
    return int(files), int(ok), int(failed), int(warnings)


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_a_batch_writes_what_single_compiles_write(tmp_path, jobs):
    inputs = corpus(tmp_path / "src")
    rules = tmp_path / "mine.rules.azee"
    rules.write_text(RULES)
    (tmp_path / "one").mkdir()
    (tmp_path / "many").mkdir()
    for path in inputs:
        done = run_cli("compile", str(path), "-o", str(tmp_path / "one" / f"{path.stem}.glb"), "--rules", str(rules),
                       "--emit-score", str(tmp_path / "one" / f"{path.stem}.score.json"))
        assert done.returncode == 0, done.stderr
    done = run_cli("compile", *map(str, inputs), "-d", str(tmp_path / "many"), "-j", jobs, "--rules", str(rules),
                   "--emit-score", f"{tmp_path / 'many'}/")
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""                       # no progress bar: the standard error is not a terminal
    assert summary(done.stdout) == (5, 5, 0, 0)
    assert "wrote" not in done.stdout              # one summary, not a line per file
    written = sorted(p.name for p in (tmp_path / "many").iterdir())
    assert written == sorted(p.name for p in (tmp_path / "one").iterdir())
    assert len(written) == 2 * len(inputs)
    for name in written:
        assert (tmp_path / "many" / name).read_bytes() == (tmp_path / "one" / name).read_bytes(), name


def test_one_bad_file_does_not_stop_the_others(tmp_path):
    inputs = corpus(tmp_path)
    bad = tmp_path / "broken.azee"
    bad.write_text(BAD)
    out = tmp_path / "out"
    out.mkdir()
    order = [inputs[0], bad, *inputs[1:]]
    done = run_cli("compile", *map(str, order), "-d", str(out))
    assert done.returncode == 1
    assert f"{bad}:2:23: error[E001]" in done.stderr
    assert "big-threatening(hot(),, )" in done.stderr and "Traceback" not in done.stderr
    assert sorted(p.stem for p in out.iterdir()) == sorted(EXAMPLES)
    assert summary(done.stdout) == (6, 5, 1, 0)


def test_j2_prints_the_same_diagnostics_in_the_same_order_as_j1(tmp_path):
    inputs = corpus(tmp_path)
    for i, text in enumerate([BAD, "hot(), oops(\n", "with-worry(hot())\nnosuchsign()\n"]):
        (tmp_path / f"bad{i}.azee").write_text(text)
    order = [str(p) for pair in zip([tmp_path / f"bad{i}.azee" for i in range(3)], inputs) for p in pair]
    runs = {}
    for jobs in ("1", "2"):
        out = tmp_path / f"out{jobs}"
        out.mkdir()
        runs[jobs] = run_cli("check", *order, "-j", jobs), run_cli("compile", *order, "-d", str(out), "-j", jobs)
    for one, two in zip(runs["1"], runs["2"]):
        assert one.returncode == two.returncode == 1
        assert one.stderr == two.stderr
        assert one.stderr.index("bad0.azee") < one.stderr.index("bad1.azee") < one.stderr.index("bad2.azee")
        assert summary(one.stdout) == summary(two.stdout)
    assert summary(runs["1"][0].stdout) == (6, 4, 2, 1)    # bad2 only warns (an unknown sign): checked
    for name in os.listdir(tmp_path / "out1"):
        assert (tmp_path / "out1" / name).read_bytes() == (tmp_path / "out2" / name).read_bytes()
    assert len(os.listdir(tmp_path / "out2")) == 4


def test_two_inputs_that_would_write_one_file_are_refused_before_anything_runs(tmp_path):
    for folder in ("a", "b"):
        corpus(tmp_path / folder, ["peacefully"])
    (tmp_path / "out").mkdir()
    a, b = tmp_path / "a" / "peacefully.azee", tmp_path / "b" / "peacefully.azee"
    done = run_cli("compile", str(a), str(tmp_path / "x.azee"), str(b), "-d", str(tmp_path / "out"))
    assert done.returncode == 2
    assert (f"error[E308]: {b} would write {tmp_path}/out/peacefully.glb, which {a} writes too") in done.stderr
    assert "E301" not in done.stderr and not os.listdir(tmp_path / "out")     # x.azee was not even read
    done = run_cli("compile", str(a), str(a), "--diagnostics", "json")
    assert done.returncode == 2
    (line,) = done.stderr.splitlines()
    assert json.loads(line)["fields"] == {"input": str(a), "first": 1, "second": 2}
    assert not (tmp_path / "a" / "peacefully.glb").exists()
    os.symlink(a, tmp_path / "link.azee")
    done = run_cli("compile", str(a), str(tmp_path / "link.azee"))
    assert f"error[E308]: {tmp_path}/link.azee is the same file as {a} (inputs 1 and 2)" in done.stderr


def test_several_inputs_need_a_folder_and_no_output_may_replace_an_input(tmp_path):
    a, b = corpus(tmp_path, ["peacefully", "with-worry"])
    for option in ("-o", "--emit-score"):
        done = run_cli("compile", str(a), str(b), option, str(tmp_path / "x.json"))
        assert done.returncode == 2
        assert f"error[E309]: {option} {tmp_path}/x.json names one file, but 2 inputs are given" in done.stderr
    assert run_cli("compile", str(a), str(b), "-o", "o", "-d", "o").returncode == 2     # one or the other
    trap = tmp_path / "with-worry.glb.azee"
    trap.write_text("hot()\n")
    done = run_cli("compile", str(a), str(tmp_path / "with-worry.glb"), "-o", f"{tmp_path}/")   # x.glb -> x.glb
    assert done.returncode == 2 and "error[E303]" in done.stderr
    done = run_cli("compile", str(a), str(b), "-d", str(tmp_path / "missing"))
    assert done.returncode == 3 and "error[E304]" in done.stderr and "missing/ does not exist" in done.stderr


def test_the_exit_status_is_the_worst_of_the_files(tmp_path):
    inputs = corpus(tmp_path / "src", ["peacefully", "with-worry"])
    bad = tmp_path / "src" / "broken.azee"
    bad.write_text(BAD)
    out = tmp_path / "out"
    out.mkdir()
    (out / "with-worry.glb").mkdir()          # that output cannot be written: E304, exit 3
    done = run_cli("compile", str(bad), *map(str, inputs), "-d", str(out))
    assert done.returncode == 3
    assert "error[E001]" in done.stderr and "error[E304]" in done.stderr
    assert (out / "peacefully.glb").stat().st_size > 100_000
    assert summary(done.stdout) == (3, 1, 2, 0)


def test_quiet_prints_no_summary_and_one_input_prints_todays_line(tmp_path):
    a, b = corpus(tmp_path, ["peacefully", "with-worry"])
    done = run_cli("compile", str(a), str(b), "-q")
    assert done.returncode == 0 and done.stdout == "" and done.stderr == ""
    done = run_cli("compile", str(a), "--progress")
    assert done.stdout.startswith(f"azeec: wrote {tmp_path}/peacefully.glb: ") and done.stderr == ""
    done = run_cli("check", str(a))
    assert (done.returncode, done.stdout, done.stderr) == (0, "", "")


def test_json_lines_of_a_batch_name_their_input(tmp_path):
    a, = corpus(tmp_path, ["peacefully"])
    bad = tmp_path / "broken.azee"
    bad.write_text(BAD)
    missing = tmp_path / "missing.azee"
    done = run_cli("check", str(a), str(bad), str(missing), "--diagnostics", "json", "-j", "2")
    lines = [json.loads(line) for line in done.stderr.splitlines()]
    assert [(d["input"], d["code"]) for d in lines] == [(str(bad), "E001"), (str(missing), "E301")]
    assert lines[0]["span"]["file"] == str(bad) and lines[0]["span"]["line"] == 2


def test_progress_is_drawn_when_forced_or_on_a_terminal_and_cleared_before_diagnostics(tmp_path):
    inputs = corpus(tmp_path)
    bad = tmp_path / "broken.azee"
    bad.write_text(BAD)
    args = ("check", str(inputs[0]), str(bad), *map(str, inputs[1:]))
    forced = subprocess.run([sys.executable, "-m", "azeec", *args, "--progress"], capture_output=True,
                            timeout=120).stderr.decode()          # bytes: a \r stays a \r
    assert "] 6/6 files, 1 failed" in forced
    assert "\r[" + "#" * 5 + "." * 25 + "] 1/6 files\x1b[K" in forced
    head, _, rest = forced.partition("broken.azee:2:23")
    assert head.endswith("\r\x1b[K" + str(tmp_path) + "/")      # the bar cleared before the diagnostic
    assert forced.endswith("\r\x1b[K")                            # and at the end
    assert "\r" not in run_cli(*args).stderr and "files" not in run_cli(*args).stderr
    assert "files" not in run_cli(*args, "--no-progress").stderr
    leader, follower = pty.openpty()                               # a real terminal: drawn unasked
    try:
        done = subprocess.run([sys.executable, "-m", "azeec", *args], stdout=subprocess.PIPE, stderr=follower,
                              timeout=120)
        os.close(follower)
        shown = b""
        while True:
            try:
                chunk = os.read(leader, 65536)
            except OSError:
                break
            if not chunk:
                break
            shown += chunk
    finally:
        os.close(leader)
    assert done.returncode == 1
    assert b"] 6/6 files, 1 failed" in shown and b"error[E001]" in shown


def _kind_of_each_input(tmp_path: Path) -> tuple[list[str], dict[str, str]]:
    """A compile that reads one file of every kind: (its command line, name -> kind)."""
    src = tmp_path / "my sign.azee"
    src.write_text("my-worry(hot())\n")
    (tmp_path / "mine.rules.azee").write_text(RULES)
    (tmp_path / "signs.toml").write_text("[signs]\nhot = 0.8\n")
    shutil.copy(ROOT / "templates" / "combine.toml", tmp_path / "combine$.toml")
    builders.gltf_with_bin(tmp_path / "avatar")
    (tmp_path / "mine.toml").write_text('name = "mine"\nextends = "azee"\n')
    kinds = {"my sign.azee": "input", "mine.rules.azee": "rules", "signs.toml": "lexicon",
             "combine$.toml": "combine", "avatar/avatar.gltf": "avatar", "avatar/avatar.bin": "buffer",
             "avatar/textures/skin.png": "image", "mine.toml": "profile"}
    return (["compile", "my sign.azee", "--rules", "mine.rules.azee", "--lexicon", "signs.toml", "--combine",
             "combine$.toml", "--avatar", "avatar/avatar.gltf", "--profile-file", "mine.toml"], kinds)


def test_a_depfile_lists_every_file_the_compile_read(tmp_path):
    argv, kinds = _kind_of_each_input(tmp_path)
    done = run_cli(*argv, "-o", "out.glb", "--emit-score", "out.json", "--depfile", "deps.d", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    text = (tmp_path / "deps.d").read_text()
    rule, _, phony = text.partition("\n\n")
    head, *prerequisites = [line.strip(" \\") for line in rule.splitlines()]
    assert head == "out.glb out.json:"
    escaped = {name: name.replace(" ", "\\ ").replace("$", "$$") for name in kinds}
    assert prerequisites == [escaped[n] for n in kinds]     # the input first, then in the order read
    assert phony.strip().split("\n\n") == [f"{escaped[n]}:" for n in list(kinds)[1:]]   # each but the input
    assert len(prerequisites) == 8
    bad = run_cli("compile", "nope.azee", "--depfile", "nope.d", cwd=tmp_path)   # written only on success
    assert bad.returncode == 1 and not (tmp_path / "nope.d").exists()


def test_an_input_list_names_the_files_to_compile_one_per_line_or_nul_separated(tmp_path):
    inputs = corpus(tmp_path / "src", ["peacefully", "with-worry", "closer-look"])
    odd = tmp_path / "src" / "-odd name.azee"             # a leading dash and a space: still an input
    shutil.copy(inputs[0], odd)
    rel = [str(p.relative_to(tmp_path)) for p in [*inputs, odd]]
    (tmp_path / "lines.txt").write_text("\n".join([rel[0], "", *rel[1:]]) + "\n")
    (tmp_path / "nul.list").write_bytes(b"\0".join(os.fsencode(r) for r in rel))
    for listing in ("lines.txt", "nul.list"):
        out = tmp_path / listing.replace(".", "-")
        out.mkdir()
        done = run_cli("compile", f"@{listing}", "-d", out.name, cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        assert summary(done.stdout)[:3] == (4, 4, 0)
        assert sorted(p.name for p in out.iterdir()) == sorted(f"{Path(r).stem}.glb" for r in rel)
        for r in rel:
            single = run_cli("compile", f"./{r}", "-o", "one.glb", cwd=tmp_path)
            assert single.returncode == 0, single.stderr
            assert (out / f"{Path(r).stem}.glb").read_bytes() == (tmp_path / "one.glb").read_bytes()
    done = run_cli("check", "@lines.txt", "--diagnostics", "json", cwd=tmp_path)
    assert done.returncode == 0 and summary(done.stdout)[:3] == (4, 4, 0), done.stderr


def test_an_input_list_that_cannot_be_used_stops_the_run_with_a_usage_error(tmp_path):
    (tmp_path / "empty.txt").write_text("\n\n")
    (tmp_path / "one.txt").write_text("a.azee\n")
    (tmp_path / "a.azee").write_text("big-threatening(hot())\n")
    missing = run_cli("compile", "@nope.txt", cwd=tmp_path)
    assert missing.returncode == 2
    assert "error[E301]: cannot read input list nope.txt: No such file or directory" in missing.stderr
    empty = run_cli("check", "@empty.txt", cwd=tmp_path)
    assert empty.returncode == 2 and "no input files: @empty.txt names none" in empty.stderr
    over = run_cli("compile", "@one.txt", "-o", "one.txt", cwd=tmp_path)     # the list is an input too
    assert over.returncode == 2 and "refusing to write over an input file: one.txt" in over.stderr
    assert (tmp_path / "one.txt").read_text() == "a.azee\n"
    value = run_cli("compile", "a.azee", "--name", "@take", "-o", "x.glb", cwd=tmp_path)   # an option's value is kept
    assert value.returncode == 0, value.stderr
    assert b'"@take"' in (tmp_path / "x.glb").read_bytes()[:200_000]


def test_md_writes_a_depfile_beside_each_output_and_depfile_one_for_a_batch(tmp_path):
    inputs = corpus(tmp_path / "src", ["peacefully", "with-worry"])
    (tmp_path / "r.rules.azee").write_text(RULES)
    (tmp_path / "out").mkdir()
    rel = [str(p.relative_to(tmp_path)) for p in inputs]
    done = run_cli("compile", *rel, "-d", "out", "-MD", "-j", "2", "--rules", "r.rules.azee", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    for path in inputs:
        assert (tmp_path / "out" / f"{path.stem}.d").read_text() == (
            f"out/{path.stem}.glb: \\\n  src/{path.stem}.azee \\\n  r.rules.azee\n\nr.rules.azee:\n")
    done = run_cli("compile", *rel, "-d", "out", "--depfile", "all.d", "--rules", "r.rules.azee", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "all.d").read_text() == (
        "out/peacefully.glb: \\\n  src/peacefully.azee \\\n  r.rules.azee\n"
        "out/with-worry.glb: \\\n  src/with-worry.azee \\\n  r.rules.azee\n\nr.rules.azee:\n")
    (tmp_path / "src" / "broken.azee").write_text(BAD)
    (tmp_path / "all.d").unlink()
    done = run_cli("compile", *rel, "src/broken.azee", "-d", "out", "--depfile", "all.d", cwd=tmp_path)
    assert done.returncode == 1 and not (tmp_path / "all.d").exists()    # only when every input compiled


@pytest.mark.parametrize("how", ["SIGTERM to azeec", "Ctrl-C to its process group"])
def test_a_signal_during_a_j2_batch_leaves_no_temporary_file(tmp_path, how):
    inputs = corpus(tmp_path / "src", ["multi-iraq-war"])
    for i in range(40):
        shutil.copy(inputs[0], tmp_path / "src" / f"u{i}.azee")
    out = tmp_path / "out"
    out.mkdir()
    files = sorted(str(p) for p in (tmp_path / "src").glob("u*.azee"))
    child = subprocess.Popen([sys.executable, "-m", "azeec", "compile", *files, "-d", str(out), "-j", "2",
                              "--sample", "240"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             start_new_session=True)
    deadline = time.monotonic() + 60
    while not list(out.glob("*.glb")) and time.monotonic() < deadline:   # the workers are writing
        time.sleep(0.005)
    if how.startswith("SIGTERM"):
        child.send_signal(signal.SIGTERM)
    else:                                        # a terminal sends it to azeec and its workers at once
        os.killpg(child.pid, signal.SIGINT)
    _, err = child.communicate(timeout=60)
    if how.startswith("SIGTERM"):
        assert child.returncode == 128 + signal.SIGTERM and err.endswith(b"azeec: stopped by SIGTERM\n"), err
    else:
        assert child.returncode == 130 and err == b"azeec: interrupted\n", err     # no "worker lost"
    left = sorted(p.name for p in out.iterdir())
    assert left and not [n for n in left if n.startswith(".azeec-")], left
    assert len(left) < len(files)                                  # it was stopped part-way
    for name in left:
        assert (out / name).stat().st_size > 100_000               # each written whole
    time.sleep(0.3)
    assert sorted(os.listdir(out)) == left                         # no worker wrote after azeec ended


def test_a_depfile_names_a_file_with_the_bytes_of_its_name(tmp_path):
    name = b"caf\xe9 #1.azee"                                    # Latin-1, not UTF-8: as the file system has it
    (tmp_path / os.fsdecode(name)).write_text("with-worry(hot())\n")
    done = subprocess.run([sys.executable, "-m", "azeec", "compile", name, "-MD"], cwd=tmp_path, capture_output=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / os.fsdecode(b"caf\xe9 #1.d")).read_bytes() == b"caf\xe9\\ \\#1.glb: \\\n  caf\xe9\\ \\#1.azee\n"
