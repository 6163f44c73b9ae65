"""The rough edges a new user hit (issue 13), each as that user meets it: through the
command line, in files, in a fresh install."""
from __future__ import annotations

import base64
import json
import os
import re
import shutil
import struct
import subprocess
import sys

import pytest

import jsbridge
from conftest import ROOT, cli, run_cli

SOURCE = "big-threatening(hot())\n"


@pytest.fixture
def utterance(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text(SOURCE)
    return src


# -- a fresh install without extras -----------------------------------------------------

def test_a_fresh_install_without_extras_plots_e305_and_builds_without_warnings(tmp_path):
    """`pip install .` into a new venv (no matplotlib), then `azeec plot`: E305 and exit 3,
    no traceback; the build itself gives no setuptools deprecation warning, and the
    installed package has its data (a compile works from another folder)."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    build = subprocess.run([str(py), "-m", "pip", "install", "-v", str(ROOT)], capture_output=True, text=True,
                           timeout=600)
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    log = build.stdout + build.stderr
    assert not re.search(r"SetuptoolsDeprecationWarning|is deprecated|will be removed", log), \
        [line for line in log.splitlines() if "eprecat" in line or "removed" in line][:10]
    assert subprocess.run([str(py), "-c", "import matplotlib"], capture_output=True).returncode != 0
    work = tmp_path / "elsewhere"
    work.mkdir()
    (work / "u.azee").write_text(SOURCE)
    azeec = venv / "bin" / "azeec"
    plot = subprocess.run([str(azeec), "plot", "u.azee"], cwd=work, capture_output=True, text=True, timeout=120)
    assert plot.returncode == 3, plot.stderr
    assert "error[E305]" in plot.stderr and "azeec[plot]" in plot.stderr
    assert "Traceback" not in plot.stderr and "internal error" not in plot.stderr
    assert not (work / "u.png").exists()
    done = subprocess.run([str(azeec), "compile", "u.azee", "--profile", "facs"], cwd=work, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0 and (work / "u.glb").stat().st_size > 100_000, done.stderr


# -- nothing to animate --------------------------------------------------------------------

@pytest.mark.parametrize("text", ["", "\n\n", "# a draft, nothing written yet\n", "   \n# note\n  # more\n"])
def test_an_input_with_nothing_to_animate_is_an_error(tmp_path, text):
    src = tmp_path / "draft.azee"
    src.write_text(text)
    code, err = cli("compile", src, "-o", tmp_path / "draft.glb")
    assert code == 1, err
    assert f"{src}:1:1: error[E013]: nothing to animate" in err
    assert not (tmp_path / "draft.glb").exists()
    assert cli("check", src)[0] == 1


# -- TOML files: nothing ignored in silence ----------------------------------------------

def test_a_lexicon_without_its_signs_table_is_reported(utterance, tmp_path):
    lexicon = tmp_path / "mine.toml"
    lexicon.write_text("# my signs\nmaison = 0.8\n")
    code, err = cli("compile", utterance, "--lexicon", lexicon)
    assert code == 1
    assert f"{lexicon}:2:1: error[E403]: unknown key 'maison' in a lexicon" in err
    assert f"{lexicon}:1:1: error[E403]: the lexicon has no [signs] table" in err
    lexicon.write_text("[sign]\nmaison = 0.8\n")
    code, err = cli("compile", utterance, "--lexicon", lexicon)
    assert code == 1 and f"{lexicon}:1:1: error[E403]: unknown key 'sign'" in err and "signs" in err


def test_unknown_keys_in_a_combine_file_are_reported(utterance, tmp_path):
    policy = tmp_path / "c.toml"
    policy.write_text('defualt = "max"\n\n[group.brows]\npolicy = "max"\nmorphs = ["AU2"]\n  morph = ["AU1"]\n')
    code, err = cli("compile", utterance, "--combine", policy)
    assert code == 1
    assert f"{policy}:1:1: error[E404]: unknown key 'defualt' in a combination file" in err
    assert "did you mean 'default'" in err or "default" in err.split("defualt")[-1]
    assert f"{policy}:6:3: error[E404]: unknown key 'morph' in [group.brows]" in err


def test_unknown_keys_in_a_profile_file_are_reported(utterance, tmp_path):
    profile = tmp_path / "p.toml"
    profile.write_text('nmae = "mine"\nkind = "identity"\n')
    code, err = cli("compile", utterance, "--profile-file", profile)
    assert code == 1
    assert f"{profile}:1:1: error[E312]: unknown key 'nmae' in a profile" in err


# -- output: .gltf, folders ----------------------------------------------------------------

def _glb_parts(data: bytes):
    length = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + length])
    size = struct.unpack_from("<I", data, 20 + length)[0]
    return doc, data[28 + length:28 + length + size]


def test_o_gltf_writes_gltf_json_with_its_buffer_embedded(utterance, tmp_path):
    assert cli("compile", utterance, "-o", tmp_path / "u.gltf")[0] == 0
    assert cli("compile", utterance, "-o", tmp_path / "u.glb")[0] == 0
    text = (tmp_path / "u.gltf").read_bytes()
    assert not text.startswith(b"glTF")
    doc = json.loads(text)
    (buffer,) = doc["buffers"]
    prefix = "data:application/octet-stream;base64,"
    assert buffer["uri"].startswith(prefix)
    glb_doc, blob = _glb_parts((tmp_path / "u.glb").read_bytes())
    assert base64.b64decode(buffer["uri"][len(prefix):]) == blob[:buffer["byteLength"]]
    del buffer["uri"]
    assert doc == glb_doc
    report = jsbridge.assert_valid(tmp_path / "u.gltf", allow_warnings=True)
    assert report["numErrors"] == 0
    seen = jsbridge.viewer_samples(tmp_path / "u.gltf", [0.0, 1.0])     # three.js reads it too
    assert len(seen["samples"]) == 2 and seen["samples"][1]["meshes"]


def test_o_a_folder_writes_the_input_name_inside_it(utterance, tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    assert cli("compile", utterance, "-o", folder)[0] == 0
    assert (folder / "u.glb").stat().st_size > 0
    assert cli("compile", utterance, "-o", f"{folder}/", "--emit-score", folder)[0] == 0
    assert json.loads((folder / "u.score.json").read_text())["blocks"]
    assert sorted(p.name for p in folder.iterdir()) == ["u.glb", "u.score.json"]


@pytest.mark.parametrize("given", ["missing/", "missing/x.glb", "missing/deeper/x.glb"])
def test_a_missing_folder_is_e304_naming_it(utterance, tmp_path, given):
    os.chdir(tmp_path)
    code, err = cli("compile", utterance, "-o", given)
    assert code == 3
    assert "error[E304]" in err and "the folder missing" in err and "does not exist" in err
    assert ".tmp" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["u.azee"]      # nothing created, no temporary file


def test_plot_follows_the_same_output_rule(utterance, tmp_path):
    pytest.importorskip("matplotlib")
    folder = tmp_path / "plots"
    folder.mkdir()
    done = run_cli("plot", str(utterance), "-o", str(folder))
    assert done.returncode == 0, done.stderr
    assert (folder / "u.png").read_bytes()[:4] == b"\x89PNG"
    done = run_cli("plot", str(utterance), "-o", str(tmp_path / "nope" / "c.png"))
    assert done.returncode == 3 and "E304" in done.stderr and "nope" in done.stderr


# -- W202 under max ------------------------------------------------------------------------

BROWS = """
# {doc}
{name}
azop
 'sig
 'nodefault
 sync
  'SIG
  ^sig
  'FACE
  key
   1
   cstr
    morph
     'AU2
     {weight}
  'start/end
  'SIG:start:{lead}
  'SIG:end:{lag}
"""


def test_w202_under_max_names_each_winner_its_times_and_the_users_file(tmp_path):
    from azeec.compiler import Options, compile_source
    rules = tmp_path / "brows.azee"
    rules.write_text(BROWS.format(doc="strong, late", name="brows-up", weight=0.7, lead=-0.25, lag=0)
                     + BROWS.format(doc="weak, long", name="brows-little", weight=0.3, lead=-0.5, lag=0.5))
    policy = tmp_path / "mine.toml"
    policy.write_text('[group.brows]\npolicy = "max"\nmorphs = ["AU2"]\n')
    result = compile_source("brows-little(brows-up(hot()))\n", "u.azee",
                            Options(rules=(rules,), combine=policy), export=False)
    found = [d for d in result.diagnostics if d.code == "W202"]
    curve = result.timeline.curves["AU2"]
    (up,) = [c for c in curve.own if c.rule == "brows-up"]
    (little,) = [c for c in curve.own if c.rule == "brows-little"]
    winners = [(d.message.split(": ")[1].split(" (")[0], d) for d in found]
    assert [w for w, _ in winners].count("brows-up") == 1
    assert [w for w, _ in winners].count("brows-little") == 2           # before brows-up rises, after it falls
    for winner, d in winners:
        start, end = (float(x) for x in re.search(r"from ([\d.]+) s to ([\d.]+) s", d.message).groups())
        mid = 0.5 * (start + end)
        strong, weak = (up, little) if winner == "brows-up" else (little, up)
        assert strong.envelope.eval([mid])[0][0] > weak.envelope.eval([mid])[0][0] > 0
        assert curve.value([mid])[0] == pytest.approx(strong.envelope.eval([mid])[0][0])
        assert str(policy) in d.hint and "templates/combine.toml" not in d.hint
    up_stretch = [d for w, d in winners if w == "brows-up"][0]
    start = float(re.search(r"from ([\d.]+) s", up_stretch.message)[1])
    # brows-up takes over where its onset passes brows-little's 0.3, not where the two first overlap
    assert abs(up.envelope.eval([start])[0][0] - little.envelope.eval([start])[0][0]) < 0.03
    assert start > max(up.envelope.start, little.envelope.start) + 0.05


# -- what compile says, --help, README -----------------------------------------------------

def test_compile_prints_one_line_on_success_unless_quiet(utterance, tmp_path):
    out = tmp_path / "u.glb"
    done = run_cli("compile", str(utterance), "-o", str(out))
    assert done.returncode == 0 and done.stderr == ""
    (line,) = done.stdout.splitlines()
    size = out.stat().st_size
    assert line.startswith(f"azeec: wrote {out}: ") and f"{size:,} bytes" in line
    assert re.search(r"\d+\.\d\d s, [\d,]+ LINEAR keys for \d+ morphs", line), line
    quiet = run_cli("compile", "-q", str(utterance), "-o", str(out))
    assert quiet.returncode == 0 and quiet.stdout == "" and quiet.stderr == ""


def _options(parser) -> dict[str, set[str]]:
    import argparse
    found = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                found[name] = {s for a in sub._actions for s in a.option_strings if s not in ("-h", "--help")}
    return found


def test_help_and_readme_list_every_option_and_exit_code():
    from azeec.cli.parser import build_parser
    parser = build_parser()
    readme = (ROOT / "README.md").read_text("utf-8")
    for command, options in _options(parser).items():
        assert f"azeec {command}" in readme, command
        missing = sorted(o for o in options if not re.search(rf"(?<![\w-]){re.escape(o)}(?![\w-])", readme))
        assert not missing, f"README does not mention azeec {command} {missing}"
    text = parser.format_help()
    for status in ("0", "1", "2", "3", "70"):
        assert re.search(rf"\b{status}\b", text.split("Exit codes")[-1]), status
        assert re.search(rf"\b{status}\b", readme.split("Exit codes")[-1][:400]), status
    compile_help = [a for a in parser._actions if a.dest == "command"][0].choices["compile"].format_help()
    assert "70 internal error" in compile_help


# -- make ----------------------------------------------------------------------------------

@pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed")
def test_make_help_lists_the_targets_and_sheet_does_not_reinstall(tmp_path):
    helped = subprocess.run(["make", "-s", "help"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert helped.returncode == 0
    for target in ("setup", "demo", "test", "js", "bpy", "examples", "sheet", "bench", "fuzz"):
        assert re.search(rf"make {target}\s+\S", helped.stdout), target
    venv = tmp_path / "venv"
    venv.mkdir()
    for marker in (".installed", ".render-installed"):
        (venv / marker).touch()
    dry = subprocess.run(["make", "-n", "sheet", f"VENV={venv}"], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert dry.returncode == 0 and "tools/sheet.py" in dry.stdout
    assert "pip install" not in dry.stdout, dry.stdout


# -- the version and what changed ----------------------------------------------------------

def test_the_version_is_0_2_0_and_its_changes_are_written_down():
    import tomllib
    from azeec import __version__
    assert __version__ == tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"] == "0.2.0"
    changelog = (ROOT / "CHANGELOG.md").read_text("utf-8")
    assert re.search(r"^## 0\.2\.0\b", changelog, re.M) and "--interpolation cubic" in changelog
    readme = (ROOT / "README.md").read_text("utf-8")
    assert "exact CUBICSPLINE keys" not in readme and "--interpolation cubic" in readme
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = doc.read_text("utf-8")
        assert not re.search(r"CUBICSPLINE \(the default\)|default(s)? (is|to) CUBICSPLINE|in exact CUBICSPLINE", text), doc


# -- the plot ------------------------------------------------------------------------------

def test_the_plot_keeps_curves_labels_and_legend_in_sight():
    pytest.importorskip("matplotlib")
    import numpy as np

    from azeec.compiler import compile_source
    from azeec.cli.plot import plot_figure
    source = ("sync('A, key(1, cstr(morph('AU12, .5), morph('AU13, .5), morph('AU6, .5))), "
              "'B, key(3, cstr(morph('AU1, .4))), 'start, 'A:end:-0.2)\nwith-chaos(continuously(hot()))\n")
    result = compile_source(source, "u.azee", export=False)
    fig = plot_figure(result, "u.azee")
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    lines = ax.get_lines()
    assert len(lines) == len(result.timeline.curves)
    for i, a in enumerate(lines):                    # curves drawn on top of each other stay told apart
        for b in lines[i + 1:]:
            if np.allclose(a.get_ydata(), b.get_ydata()):
                assert a.get_linestyle() != b.get_linestyle() or a.get_linewidth() != b.get_linewidth()
    legend = ax.get_legend().get_window_extent(renderer)
    assert not legend.overlaps(ax.get_window_extent(renderer)), "the legend covers the curves"
    page = fig.bbox
    for text in fig.axes[1].texts:
        box = text.get_window_extent(renderer)
        assert page.x0 <= box.x0 and box.x1 <= page.x1 + 0.5, text.get_text()
    import matplotlib.pyplot as plt
    plt.close(fig)
