"""CLI latency of a one-sign compile, split by stage (issue 7, item 1).

  * whole: `azeec compile one.azee -o one.glb` as a user runs it (subprocess wall clock);
  * interpreter start: `python -c pass`;
  * the rest: a fresh process per run (bench/_stage_child.py) that times the imports per
    package, then azeec's stage functions called the way compile_source calls them.
Medians of --runs runs (default 15). Also lists the slowest imports (`python -X importtime`).

    .venv/bin/python bench/latency.py [--runs N]
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _pipeline import AZEEC, BENCH, ONE_SIGN, PY, ROOT, fmt_s, machine, median, run_json, save, verify_stages, wall  # noqa: E402

TARGET_S = 0.15
AZEEC_MODULES = ("azeec.cli.app", "azeec.compiler", "azeec.data.library", "azeec.data.morphset", "azeec.language.parse", "azeec.pipeline.resolve",
                 "azeec.pipeline.keys", "azeec.pipeline.schedule", "azeec.gltf.avatar", "azeec.gltf.export", "azeec.base.output")


def parse_importtime(stderr: str) -> list[dict]:
    rows = []
    for line in stderr.splitlines():
        m = re.match(r"import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)", line)
        if m:
            rows.append(dict(module=m.group(4), self_ms=int(m.group(1)) / 1000, cumulative_ms=int(m.group(2)) / 1000,
                             depth=len(m.group(3)) // 2))
    return rows


def by_package(rows: list[dict]) -> dict[str, float]:
    """Own import time (sum of self times) per top-level package; stdlib pooled."""
    out: dict[str, float] = {}
    for r in rows:
        root = r["module"].split(".")[0]
        key = "stdlib" if root in sys.stdlib_module_names else root
        out[key] = out.get(key, 0.0) + r["self_ms"] / 1000
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def importtime_runs(src: Path, out: Path, runs: int) -> dict:
    """`python -X importtime -m azeec compile` as a user's run, its imports per package."""
    per_run, last = [], []
    for _ in range(runs):
        proc = subprocess.run([str(PY), "-X", "importtime", "-m", "azeec", "compile", str(src), "-o", str(out)],
                              capture_output=True, text=True, check=True)
        last = parse_importtime(proc.stderr)
        per_run.append(by_package(last))
    keys = {k for r in per_run for k in r}
    packages = {k: median([r.get(k, 0.0) for r in per_run]) for k in keys}
    slowest = sorted(last, key=lambda r: -r["self_ms"])[:12]
    return dict(packages_s=dict(sorted(packages.items(), key=lambda kv: -kv[1])),
                total_s=median([sum(r.values()) for r in per_run]), slowest_self=slowest)


def bytecode_state() -> dict:
    """Whether azeec's modules have current bytecode (`make bytecode`, as pip writes it for
    an installed package): without it every run compiles them from source."""
    import importlib.util
    modules = sorted((ROOT / "azeec").glob("*.py"))
    stale = [m.name for m in modules
             if not (Path(importlib.util.cache_from_source(str(m))).exists()
                     and Path(importlib.util.cache_from_source(str(m))).stat().st_mtime >= m.stat().st_mtime)]
    return dict(modules=len(modules), without_current_bytecode=stale)


def run(runs: int = 15) -> dict:
    with tempfile.TemporaryDirectory(prefix="azeec-bench-") as tmp:
        src = Path(tmp) / "one.azee"
        src.write_text(ONE_SIGN)
        out = Path(tmp) / "one.glb"
        start = wall([str(PY), "-c", "pass"], runs)
        whole = wall([str(AZEEC), "compile", str(src), "-o", str(out)], runs)
        whole_m = wall([str(PY), "-m", "azeec", "compile", str(src), "-o", str(out)], max(3, runs // 3))
        version = wall([str(AZEEC), "--version"], runs)
        children = [run_json([str(PY), str(BENCH / "_stage_child.py"), str(src), str(out)]) for _ in range(runs)]
        imports = importtime_runs(src, out, max(5, runs // 2))
        env = dict(os.environ, AZEEC_NO_CACHE="1")
        no_cache = wall([str(AZEEC), "compile", str(src), "-o", str(out)], max(5, runs // 2), env=env)
    stages = {k: median([c["times"][k] for c in children]) for k in children[0]["times"]}
    stages.pop("bench helper", None)
    in_process = median([c["total_in_process"] for c in children])
    data = dict(
        machine=machine(), runs=runs, target_s=TARGET_S,
        whole_wall_s=median(whole), whole_wall_all=whole, python_m_azeec_wall_s=median(whole_m),
        interpreter_start_s=median(start), azeec_version_wall_s=median(version),
        stages_s=stages, child_in_process_s=in_process,
        stage_split_matches_compile_source=verify_stages(),
        whole_wall_no_cache_s=median(no_cache), importtime=imports, info=children[0]["info"],
        third_party=sorted({m.split(".")[0] for m in children[0]["modules"]} - {"azeec", "_pipeline", "__main__"}),
        bytecode=bytecode_state(),
    )
    data["pass"] = data["whole_wall_s"] <= TARGET_S
    return data


def table(d: dict) -> str:
    lines = [f"one-sign `azeec compile` (median of {d['runs']} runs)", f"  {'whole, as a user runs it':40} "
             f"{fmt_s(d['whole_wall_s']):>10}   target <= {TARGET_S} s: {'PASS' if d['pass'] else 'MISS'}",
             f"  {'  interpreter start (python -c pass)':40} {fmt_s(d['interpreter_start_s']):>10}"]
    for k, v in d["stages_s"].items():
        lines.append(f"  {'  ' + k:40} {fmt_s(v):>10}")
    unaccounted = d["whole_wall_s"] - d["interpreter_start_s"] - sum(d["stages_s"].values())
    lines.append(f"  {'  rest (whole - parts: argparse, exit, noise)':40} {fmt_s(unaccounted):>10}")
    lines.append(f"  {'whole, cold template cache (AZEEC_NO_CACHE=1)':40} {fmt_s(d['whole_wall_no_cache_s']):>10}")
    lines.append(f"  {'azeec --version':40} {fmt_s(d['azeec_version_wall_s']):>10}")
    lines.append("  imports by package (-X importtime, own time): " + ", ".join(
        f"{k} {v * 1000:.0f} ms" for k, v in list(d["importtime"]["packages_s"].items())[:6]))
    lines.append("  slowest modules (self): " + ", ".join(
        f"{r['module']} {r['self_ms']:.1f} ms" for r in d["importtime"]["slowest_self"][:8]))
    stale = d["bytecode"]["without_current_bytecode"]
    lines.append(f"  bytecode: {'current for all' if not stale else f'MISSING for {len(stale)} of'} "
                 f"{d['bytecode']['modules']} azeec modules" + (" (run `make bytecode`)" if stale else ""))
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=15)
    d = run(max(10, ap.parse_args().runs))
    print(table(d))
    print(f"wrote {save('latency', d)}")


if __name__ == "__main__":
    main()
