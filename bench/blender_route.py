"""azeec against the Blender route on the same content (issue 7, item 4; paired in issue 17).

Blender route: a fresh bpy process (its own venv: bpy 5.0.1 needs Python 3.11 and numpy<2)
imports the built-in avatar .glb, keys the shape keys with the weights of azeec's own
`--sample 30` file (same key times, same values, read back from that file), and exports a
.glb (bench/blender_keying.py). Its wall clock includes Blender's start-up, as azeec's
includes Python's. Blender routes, each exported with the exporter's default morph normals
(a normal delta per vertex and shape key, about 5x the file) and with them off (position
deltas only, closer to what azeec writes):

  insert   `keyframe_insert` per key, as scripts and tutorials key shape keys;
  foreach  fcurves filled with `keyframe_points.foreach_set`, the fastest Python route.

Paired: each round runs azeec (`--sample 30`, and the default) and every Blender route one
after another, the order reversed every other round, and each Blender wall is divided by
azeec's `--sample 30` wall of the same round; the figure is the median of those ratios. The
target is judged on the routes with morph normals off, at one sign and at one application of
every facial rule. Blender runs in the tests' bpy venv (`make bpy`: ~/.cache/azeec/venv-bpy-5.0.1,
or $AZEEC_BENCH_BPY_VENV, $AZEEC_BPY_VENV), created if missing; if bpy cannot be installed the
row says "skipped: ..." and the bench goes on.

    .venv/bin/python bench/blender_route.py [--runs 3] [--no-install]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _pipeline import AZEEC, BENCH, ONE_SIGN, facial_rules, fmt_s, generate, machine, median, run_json, save  # noqa: E402,E501

TARGET_SPEEDUP = 10.0
FPS = 30.0
# the tests' Blender venv (`make bpy`), unless the bench is given its own
VENV = Path(os.environ.get("AZEEC_BENCH_BPY_VENV") or os.environ.get("AZEEC_BPY_VENV")
            or Path.home() / ".cache" / "azeec" / "venv-bpy-5.0.1")
REQUIREMENTS = Path(__file__).resolve().parent.parent / "tools" / "blender" / "requirements.txt"
# (label, keying method, export_morph_normal)
ROUTES = (("insert, morph normals on (exporter default)", "insert", True),
          ("insert, morph normals off", "insert", False),
          ("foreach, morph normals off", "foreach", False))
JUDGED = tuple(label for label, _, normals in ROUTES if not normals)


def bpy_python(install: bool = True) -> tuple[Path | None, str]:
    """The bpy venv's python, creating it if needed; (None, reason) when impossible."""
    py = VENV / "bin" / "python"
    probe = [str(py), "-c", "import bpy, sys; print(bpy.app.version_string)"]
    if py.exists() and subprocess.run(probe, capture_output=True).returncode == 0:
        return py, "ok"
    if not install:
        return None, f"no working bpy venv at {VENV} (--no-install)"
    base = shutil.which("python3.11")
    if base is None:
        return None, "bpy 5.0 needs Python 3.11 and no python3.11 is on PATH"
    VENV.parent.mkdir(parents=True, exist_ok=True)
    print(f"creating {VENV} and installing bpy (about 400 MB, once)...", file=sys.stderr)
    steps = [[base, "-m", "venv", str(VENV)], [str(VENV / "bin" / "pip"), "install", "-q", "-r", str(REQUIREMENTS)]]
    for step in steps:
        proc = subprocess.run(step, capture_output=True, text=True)
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["?"]
            return None, f"`{' '.join(step[-2:])}` failed: {tail[0][:200]}"
    if subprocess.run(probe, capture_output=True).returncode != 0:
        return None, "bpy installed but `import bpy` fails"
    return py, "installed"


def job_for(glb: Path, workdir: Path, method: str, normals: bool) -> tuple[Path, dict]:
    """A Blender job keying what azeec's `--sample 30` file plays: its key times and, per
    shape key (the mesh's extras.targetNames), the weights of its animation."""
    from azeec.gltf.container import accessor_array, read_glb

    doc = read_glb(glb.read_bytes(), str(glb))
    gltf = doc.gltf
    weights: dict[str, list[float]] = {}
    times: list[float] = []
    for animation in gltf.get("animations", []):
        for channel in animation["channels"]:
            if channel["target"].get("path") != "weights":
                continue
            sampler = animation["samplers"][channel["sampler"]]
            names = gltf["meshes"][gltf["nodes"][channel["target"]["node"]]["mesh"]]["extras"]["targetNames"]
            t = accessor_array(gltf, doc.blob, sampler["input"])[:, 0]
            w = accessor_array(gltf, doc.blob, sampler["output"])[:, 0].reshape(len(t), len(names))
            times = [float(x) for x in t]
            for index, name in enumerate(names):
                if w[:, index].any():
                    weights[name] = [float(v) for v in w[:, index]]
    avatar_path = workdir / "avatar.glb"
    if not avatar_path.exists():
        from azeec.gltf.avatar import builtin_avatar_bytes
        avatar_path.write_bytes(builtin_avatar_bytes())
    tag = f"{method}-{'normals' if normals else 'no-normals'}"
    job = dict(avatar=str(avatar_path), output=str(workdir / f"blender-{tag}.glb"), fps=FPS, method=method,
               times=times, weights=weights, interpolation="LINEAR", morph_normals=normals)
    path = workdir / f"job-{tag}.json"
    path.write_text(json.dumps(job))
    return path, dict(keys=len(times), shape_keys=len(weights), values=len(times) * len(weights))


def _wall(args: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - start


def run(runs: int = 3, install: bool = True) -> dict:
    rules = facial_rules()
    contents = {"one sign": ONE_SIGN, f"{len(rules)} facial rules": generate(len(rules), rules)}
    data = dict(machine=machine(), runs=runs, fps=FPS, target_speedup=TARGET_SPEEDUP, judged=list(JUDGED), rows=[])
    py, status = bpy_python(install)
    data["bpy"] = status
    with tempfile.TemporaryDirectory(prefix="azeec-bench-bpy-") as tmp:
        work = Path(tmp)
        for label, text in contents.items():
            src = work / "route.azee"
            src.write_text(text)
            a30 = [str(AZEEC), "compile", str(src), "--sample", f"{FPS:g}", "-o", str(work / "a30.glb"), "-q"]
            default = [str(AZEEC), "compile", str(src), "-o", str(work / "a.glb"), "-q"]
            _wall(a30)
            row = dict(content=label, azeec_bytes=(work / "a30.glb").stat().st_size)
            if py is None:
                row["blender"] = f"skipped: {status}"
                row["azeec_sample30_wall_s"] = median([_wall(a30) for _ in range(max(5, runs))])
                data["rows"].append(row)
                continue
            jobs = {}
            for route, method, normals in ROUTES:
                jobs[route], row["content_shape"] = job_for(work / "a30.glb", work, method, normals)
            steps = {"azeec --sample 30": lambda: _wall(a30), "azeec default": lambda: _wall(default)}
            blender_out: dict[str, dict] = {}

            def blender(route):
                start = time.perf_counter()
                blender_out[route] = run_json([str(py), str(BENCH / "blender_keying.py"), str(jobs[route])],
                                              timeout=900)
                return time.perf_counter() - start
            for route, _, _ in ROUTES:
                steps[route] = lambda route=route: blender(route)
            walls: dict[str, list[float]] = {k: [] for k in steps}
            ratios: dict[str, list[float]] = {route: [] for route, _, _ in ROUTES}
            try:
                for r in range(runs):
                    this = {}
                    for name in (list(steps) if r % 2 == 0 else list(reversed(steps))):
                        this[name] = steps[name]()
                        walls[name].append(this[name])
                    for route in ratios:
                        ratios[route].append(this[route] / this["azeec --sample 30"])
            except Exception as exc:
                row["blender"] = f"failed: {str(exc)[-300:]}"
                data["rows"].append(row)
                continue
            row["azeec_sample30_wall_s"] = median(walls["azeec --sample 30"])
            row["azeec_default_wall_s"] = median(walls["azeec default"])
            row["routes"] = {route: dict(wall_s=median(walls[route]), speedup=statistics.median(ratios[route]),
                                         speedup_per_round=ratios[route], bytes=blender_out[route]["bytes"],
                                         stages_s=blender_out[route]["times"], keys_set=blender_out[route]["keys_set"],
                                         blender=blender_out[route]["blender"])
                             for route in ratios}
            data["rows"].append(row)
    judged = [r["routes"][route]["speedup"] for r in data["rows"] if "routes" in r for route in JUDGED]
    if judged and all("routes" in r for r in data["rows"]):
        data["speedup_min"] = min(judged)
        data["pass_"] = data["speedup_min"] >= TARGET_SPEEDUP
    return data


def table(d: dict) -> str:
    lines = [f"Blender route (bpy {d['bpy']}) vs azeec, same keys ({d['fps']:g} fps), wall incl. start-up; "
             f"speed-up = median over {d['runs']} paired rounds of Blender / azeec --sample 30"]
    for r in d["rows"]:
        shape = r.get("content_shape")
        lines.append(f"  {r['content']}: azeec --sample 30 {fmt_s(r.get('azeec_sample30_wall_s'))} "
                     f"({r['azeec_bytes']:,} B), default {fmt_s(r.get('azeec_default_wall_s'))}"
                     + (f"; {shape['keys']} keys x {shape['shape_keys']} shape keys" if shape else ""))
        if "routes" not in r:
            lines.append(f"    blender: {r.get('blender')}")
            continue
        for route, b in r["routes"].items():
            st = ", ".join(f"{k} {fmt_s(v)}" for k, v in b["stages_s"].items())
            rounds = " ".join(f"{x:.1f}" for x in b["speedup_per_round"])
            lines.append(f"    {route:45} {fmt_s(b['wall_s']):>9} = {b['speedup']:5.1f}x azeec (rounds {rounds}) "
                         f"{b['bytes']:,} B [{st}]")
    if "speedup_min" in d:
        lines.append(f"  azeec is {d['speedup_min']:.1f}x faster than the fastest Blender route with morph normals off "
                     f"(target >= {TARGET_SPEEDUP:g}x at each content): {'PASS' if d['pass_'] else 'MISS'}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--no-install", action="store_true", help="do not create the bpy venv")
    a = ap.parse_args()
    d = run(a.runs, not a.no_install)
    print(table(d))
    print(f"wrote {save('blender_route', d)}")


if __name__ == "__main__":
    main()
