"""azeec against the Blender route on the same content, in one run (issue 7, item 4).

Blender route: a fresh bpy process (its own venv: bpy 5.0.1 needs Python 3.11 and numpy<2)
imports the built-in avatar .glb, keys the shape keys with the per-target weights azeec's
scheduler produced at the same key times (azeec's `--sample 30` keyframes, mapped through the
same bindings as azeec's export), and exports a .glb (bench/blender_keying.py). Its wall clock
includes Blender's start-up. azeec route: `azeec compile --sample 30` (same keys) and
`azeec compile` (the default output), wall clock. Blender runs in the tests' bpy venv
(`make bpy`: ~/.cache/azeec/venv-bpy-5.0.1, or $AZEEC_BENCH_BPY_VENV, $AZEEC_BPY_VENV), created
if missing; if bpy cannot be installed the row says "skipped: ..." and the bench goes on.

    .venv/bin/python bench/blender_route.py [--runs 3] [--no-install]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _pipeline import AZEEC, BENCH, ONE_SIGN, facial_rules, fmt_s, generate, machine, median, run_json, save, wall  # noqa: E402,E501

TARGET_SPEEDUP = 10.0
FPS = 30.0
# the tests' Blender venv (`make bpy`), unless the bench is given its own
VENV = Path(os.environ.get("AZEEC_BENCH_BPY_VENV") or os.environ.get("AZEEC_BPY_VENV")
            or Path.home() / ".cache" / "azeec" / "venv-bpy-5.0.1")
REQUIREMENTS = Path(__file__).resolve().parent.parent / "tools" / "blender" / "requirements.txt"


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


def job_for(text: str, workdir: Path, method: str) -> tuple[Path, dict]:
    """The keys azeec's `--sample 30` compile writes, per avatar shape key, as a job file."""
    from azeec.gltf.avatar import builtin_avatar_bytes, load_avatar
    from azeec.compiler import Options, compile_source
    from azeec.gltf.export import bind, weight_matrix

    result = compile_source(text, "route.azee", Options(sample_fps=FPS), export=False)
    keyframes = result.keyframes
    avatar = load_avatar()
    bindings, _ = bind(avatar, keyframes)
    weights: dict[str, list[float]] = {}
    for binding in bindings:
        matrix = weight_matrix(binding, keyframes)
        used = sorted({index for _, index, _ in binding.columns})
        for index in used:
            weights[binding.target.names[index]] = [float(v) for v in matrix[:, index]]
    avatar_path = workdir / "avatar.glb"
    avatar_path.write_bytes(builtin_avatar_bytes())
    job = dict(avatar=str(avatar_path), output=str(workdir / f"blender-{method}.glb"), fps=FPS, method=method,
               times=[float(t) for t in keyframes.times], weights=weights, interpolation="LINEAR")
    path = workdir / f"job-{method}.json"
    path.write_text(json.dumps(job))
    return path, dict(keys=len(job["times"]), shape_keys=len(weights), duration_s=result.score.duration,
                      values=len(job["times"]) * len(weights))


def run(runs: int = 3, install: bool = True) -> dict:
    rules = facial_rules()
    contents = {"one sign": ONE_SIGN, f"{len(rules)} facial rules": generate(len(rules), rules)}
    data = dict(machine=machine(), runs=runs, fps=FPS, target_speedup=TARGET_SPEEDUP, rows=[])
    py, status = bpy_python(install)
    data["bpy"] = status
    with tempfile.TemporaryDirectory(prefix="azeec-bench-bpy-") as tmp:
        work = Path(tmp)
        for label, text in contents.items():
            src = work / "route.azee"
            src.write_text(text)
            row = dict(content=label, azeec_sample30_wall_s=median(wall(
                [str(AZEEC), "compile", str(src), "--sample", f"{FPS:g}", "-o", str(work / "a30.glb")], max(5, runs))),
                azeec_cubic_wall_s=median(wall([str(AZEEC), "compile", str(src), "-o", str(work / "a.glb")],
                                                max(5, runs))))
            row["azeec_bytes"] = (work / "a30.glb").stat().st_size
            if py is None:
                row["blender"] = f"skipped: {status}"
                data["rows"].append(row)
                continue
            for method in ("insert", "foreach"):
                job, shape = job_for(text, work, method)
                row["content_shape"] = shape
                walls, inner = [], []
                for _ in range(runs):
                    start = time.perf_counter()
                    try:
                        inner.append(run_json([str(py), str(BENCH / "blender_keying.py"), str(job)], timeout=900))
                    except Exception as exc:
                        row[f"blender_{method}"] = f"failed: {str(exc)[-300:]}"
                        break
                    walls.append(time.perf_counter() - start)
                if not inner:
                    continue
                stages = {k: median([r["times"][k] for r in inner]) for k in inner[0]["times"]}
                row[f"blender_{method}"] = dict(wall_s=median(walls), stages_s=stages, bytes=inner[0]["bytes"],
                                                keys_set=inner[0]["keys_set"], channels=inner[0]["channels"],
                                                blender=inner[0]["blender"])
                row[f"speedup_{method}"] = median(walls) / row["azeec_sample30_wall_s"]
            data["rows"].append(row)
    speedups = [r.get("speedup_insert") for r in data["rows"] if r.get("speedup_insert")]
    if speedups:
        data["speedup_min"] = min(speedups)
        data["pass_"] = data["speedup_min"] >= TARGET_SPEEDUP
    return data


def table(d: dict) -> str:
    lines = [f"Blender route (bpy {d['bpy']}) vs azeec, same keys ({d['fps']:g} fps), wall incl. start-up, "
             f"median of {d['runs']}"]
    for r in d["rows"]:
        lines.append(f"  {r['content']}: azeec --sample 30 {fmt_s(r['azeec_sample30_wall_s'])}, "
                     f"azeec default {fmt_s(r['azeec_cubic_wall_s'])}"
                     + (f"; {r['content_shape']['keys']} keys x {r['content_shape']['shape_keys']} shape keys"
                        if "content_shape" in r else ""))
        if "blender" in r:
            lines.append(f"    blender: {r['blender']}")
            continue
        for method in ("insert", "foreach"):
            b = r.get(f"blender_{method}")
            if not isinstance(b, dict):
                lines.append(f"    blender {method}: {b}")
                continue
            st = ", ".join(f"{k} {fmt_s(v)}" for k, v in b["stages_s"].items())
            lines.append(f"    blender ({method:7}) {fmt_s(b['wall_s']):>9} = {r[f'speedup_{method}']:.1f}x azeec "
                         f"[{st}] {b['bytes']:,} B")
    if "speedup_min" in d:
        lines.append(f"  azeec is {d['speedup_min']:.1f}x faster than the keyframe_insert Blender route "
                     f"(target >= {TARGET_SPEEDUP:g}x): {'PASS' if d['pass_'] else 'MISS'}")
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
