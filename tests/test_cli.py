"""The command line as a user meets it: help, exit codes, diagnostics."""
from __future__ import annotations

import argparse
import re

import pytest

from azeec import __version__
from azeec.cli.commands import COMMANDS
from azeec.cli.parser import COMMANDS as NAMES, Formatter, build_parser, parse
from conftest import run_cli

DIAGNOSTIC = re.compile(r"^(?P<file>[^:\n]+):(?P<line>\d+):(?P<col>\d+): (?P<sev>error|warning)\[(?P<code>[EW]\d{3})\]: ",
                        re.M)


def caret_column(stderr: str) -> int:
    """Column (1-based) of the caret under the quoted source line."""
    lines = stderr.splitlines()
    for i, line in enumerate(lines):
        if "^" in line and "|" in line and i > 0 and "|" in lines[i - 1]:
            return line.index("^") - line.index("|") - 1
    raise AssertionError(f"no caret in:\n{stderr}")


def test_help_and_version():
    shown = run_cli("--help")
    assert shown.returncode == 0
    for command in ("compile", "check", "rules", "morphs"):
        assert command in shown.stdout
    assert "Exit codes" in shown.stdout
    assert run_cli("--version").stdout.strip() == f"azeec {__version__}"


def test_usage_errors_exit_2():
    assert run_cli().returncode == 2
    assert run_cli("compile").returncode == 2
    assert run_cli("frobnicate").returncode == 2
    assert run_cli("compile", "x.azee", "--sample", "-3").returncode == 2


def test_a_commands_own_parser_reads_it_as_the_whole_parser_does(capsys):
    """A run builds only the parser of the command it names: the same commands as the
    dispatcher's, and the same reading, help and usage errors."""
    whole = build_parser()
    assert set(NAMES) == set(COMMANDS) == set(next(a for a in whole._actions if a.dest == "command").choices)
    for argv in (["compile", "a.azee", "-o", "a.glb", "b.azee", "--rest", "1", "-j", "2", "--no-progress"],
                 ["check", "a.azee", "--diagnostics", "json"], ["fmt", "a.azee", "--to", "vertical"],
                 ["view", "a.azee", "--port", "0"], ["rules", "--check"], ["morphs"], ["avatar-check", "x.glb"],
                 ["plot", "a.azee", "--blinks"]):
        assert vars(parse(build_parser(argv), argv)) == vars(parse(whole, argv)), argv
        shown = []
        for parser in (build_parser([argv[0]]), whole):
            with pytest.raises(SystemExit):
                parser.parse_args([argv[0], "--help"])
            with pytest.raises(SystemExit):
                parser.parse_args([argv[0], "--no-such-option"])
            shown.append(capsys.readouterr())
        assert shown[0] == shown[1] and "usage: azeec " + argv[0] in shown[0].out, argv
    assert isinstance(build_parser(["--version"]), argparse.ArgumentParser)


@pytest.mark.parametrize("columns", [None, "50", "200", "0", "-3", "wide"])
def test_help_is_as_wide_as_argparse_makes_it(monkeypatch, columns):
    """The parser's formatter sizes itself without shutil, as argparse's own does with it."""
    if columns is None:
        monkeypatch.delenv("COLUMNS", raising=False)
    else:
        monkeypatch.setenv("COLUMNS", columns)
    mine, theirs = Formatter("azeec"), argparse.RawDescriptionHelpFormatter("azeec")
    assert (mine._width, mine._max_help_position) == (theirs._width, theirs._max_help_position)


def test_malformed_file_gives_location_caret_and_exit_1(tmp_path):
    src = tmp_path / "broken.azee"
    src.write_text("# a typo on line 2\nbig-threatening(hot(),, )\n")
    out = tmp_path / "broken.glb"
    done = run_cli("compile", str(src), "-o", str(out))
    assert done.returncode == 1
    assert "Traceback" not in done.stderr
    match = DIAGNOSTIC.search(done.stderr)
    assert match, done.stderr
    assert match["file"] == str(src) and match["line"] == "2" and match["col"] == "23"
    assert match["code"] == "E001"
    assert "big-threatening(hot(),, )" in done.stderr
    assert caret_column(done.stderr) == 23
    assert not out.exists()


def test_unterminated_expression_points_at_the_end(tmp_path):
    src = tmp_path / "open.azee"
    src.write_text("with-surprise(hot()\n")
    done = run_cli("check", str(src))
    assert done.returncode == 1
    assert 'error[E002]' in done.stderr and 'expected ")"' in done.stderr


def test_unknown_rule_suggests_the_nearest_names(tmp_path):
    src = tmp_path / "typo.azee"
    src.write_text("big-threatning(hot())\n")
    done = run_cli("check", str(src))
    assert done.returncode == 1
    assert f"{src}:1:1: error[E101]: unknown rule big-threatning" in done.stderr
    assert "did you mean big-threatening" in done.stderr


def test_unknown_morph_suggests_morph_ids(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text("sync('SIG, hot(), 'FACE, key(1, cstr(morph('AU121, .5))))\n")
    done = run_cli("check", str(src))
    assert done.returncode == 1
    assert "error[E106]: unknown morph 'AU121" in done.stderr
    assert "'AU12" in done.stderr


def test_unknown_sign_is_a_warning_and_still_compiles(tmp_path):
    src = tmp_path / "sign.azee"
    src.write_text("big-threatening(frobnitz())\n")
    out = tmp_path / "sign.glb"
    done = run_cli("compile", str(src), "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert "warning[W101]: unknown sign frobnitz" in done.stderr
    assert out.exists()


def test_vertical_indentation_error(tmp_path):
    src = tmp_path / "v.azee"
    src.write_text(":big-threatening\n    :hot\n  :cold\n")
    done = run_cli("check", str(src))
    assert done.returncode == 1
    assert f"{src}:3:1: error[E003]" in done.stderr


def test_failed_compile_leaves_an_existing_output_untouched(tmp_path):
    src = tmp_path / "bad.azee"
    src.write_text("big-threatening(\n")
    out = tmp_path / "keep.glb"
    out.write_bytes(b"precious")
    assert run_cli("compile", str(src), "-o", str(out)).returncode == 1
    assert out.read_bytes() == b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.azee", "keep.glb"]


def test_refuses_to_overwrite_its_input(tmp_path):
    src = tmp_path / "same.azee"
    src.write_text("big-threatening(hot())\n")
    done = run_cli("compile", str(src), "-o", str(src))
    assert done.returncode == 2
    assert "E303" in done.stderr
    assert src.read_text() == "big-threatening(hot())\n"


def test_default_output_sits_beside_the_input(tmp_path):
    src = tmp_path / "hello.azee"
    src.write_text("big-threatening(hot())\n")
    assert run_cli("compile", str(src)).returncode == 0
    assert (tmp_path / "hello.glb").stat().st_size > 0


def test_rules_and_morphs_listings():
    rules = run_cli("rules")
    assert rules.returncode == 0
    assert re.search(r"^big-threatening\(sig\)\s+\S", rules.stdout, re.M)
    assert re.search(r"^no-worries\(sig\)\s+\S", rules.stdout, re.M)
    morphs = run_cli("morphs")
    assert morphs.returncode == 0
    rows = [line for line in morphs.stdout.splitlines() if re.match(r"^(AU\d|tongue_)", line)]
    assert len(rows) == 94
    assert any(line.startswith("AU43_L") and "Eye Close" in line for line in rows)
    carried = {line.split(": ", 1)[0]: line.split(": ", 1)[1].split(", ") for line in morphs.stdout.splitlines()
               if line.startswith("carried, not animated")}
    assert "fist_close" in carried["carried, not animated (hand)"]
    assert carried["carried, not animated (head)"] == [f"AU{n}" for n in range(51, 59)]
    assert re.search(r"^sth-sticks-out\(sig\)\s+alias of something-sticks-out", rules.stdout, re.M)


def test_errors_keep_their_exit_status_when_nobody_reads_stderr(tmp_path):
    """`azeec check bad.azee 2>&-`-like pipelines: a closed stderr must not turn exit 1 into 0."""
    import os
    import subprocess
    import sys
    src = tmp_path / "bad.azee"
    src.write_text("no-such-rule(hot())\n")
    read, write = os.pipe()
    os.close(read)
    try:
        for args in (["check", str(src)], ["compile", str(src), "-o", str(tmp_path / "bad.glb")]):
            proc = subprocess.run([sys.executable, "-m", "azeec", *args], stderr=write, stdout=subprocess.DEVNULL,
                                  timeout=120)
            assert proc.returncode == 1, args
    finally:
        os.close(write)
    assert not (tmp_path / "bad.glb").exists()


def _json_lines(stderr: str) -> list[dict]:
    import json
    return [json.loads(line) for line in stderr.splitlines()]


def test_every_command_takes_diagnostics_json_with_the_same_exit_codes(tmp_path):
    """Each command's failure, as text and as JSON lines: same status, same codes, nothing else on stderr."""
    bad = tmp_path / "bad.azee"
    bad.write_text("big-threatning(hot())\n")
    good = tmp_path / "good.azee"
    good.write_text("hot()\n")
    rules = tmp_path / "r.azee"
    rules.write_text("wobble\nazop\n 'w\n 'nodefault\n key\n  1\n  cstr\n   morph\n    'AU12\n    ^w\n    ^w\n")
    not_glb = tmp_path / "a.glb"
    not_glb.write_bytes(b"not a glb")
    runs = {
        "compile": (["compile", str(bad), "-o", str(tmp_path / "x.glb")], 1, ["E101"]),
        "check": (["check", str(bad)], 1, ["E101"]),
        "plot": (["plot", str(bad), "-o", str(tmp_path / "x.png")], 1, ["E101"]),
        "rules": (["rules", "--check", "--rules", str(rules)], 1, ["E113"]),
        "fmt": (["fmt", "--to", "vertical", str(tmp_path / "missing.azee")], 1, ["E301"]),
        "avatar-check": (["avatar-check", str(not_glb)], 1, ["E501"]),
        "view": (["view", str(bad), "--static", str(tmp_path / "x.html")], 1, ["E101"]),
        "compile -o missing/": (["compile", str(good), "-o", str(tmp_path / "no" / "x.glb")], 3, ["E304"]),
        "compile over its input": (["compile", str(good), "-o", str(good)], 2, ["E303"]),
    }
    for name, (args, status, codes) in runs.items():
        text = run_cli(*args)
        as_json = run_cli(*args, "--diagnostics", "json")
        assert text.returncode == as_json.returncode == status, (name, text.stderr, as_json.stderr)
        found = _json_lines(as_json.stderr)
        assert [d["code"] for d in found] == codes == re.findall(r"error\[(E\d{3})\]", text.stderr), \
            (name, text.stderr, as_json.stderr)
        assert text.stdout == as_json.stdout, name
        assert all(f"error[{d['code']}]: {d['message']}" in text.stderr for d in found), (name, text.stderr)
    morphs = run_cli("morphs", "--diagnostics", "json")
    assert morphs.returncode == 0 and morphs.stderr == "" and "AU12" in morphs.stdout


def test_usage_errors_as_json_exit_2():
    shown = run_cli("compile", "x.azee", "--sample", "-3", "--diagnostics", "json")
    (found,) = _json_lines(shown.stderr)
    assert shown.returncode == 2 and found["code"] is None and found["severity"] == "error"
    assert "--sample" in found["message"] and found["span"] is None
    shown = run_cli("compile", "x.azee", "--sample", "30", "--interpolation", "cubic", "--diagnostics", "json")
    (found,) = _json_lines(shown.stderr)
    assert shown.returncode == 2 and found["message"].startswith("--sample writes LINEAR keys")
