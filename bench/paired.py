"""Paired benchmark runs (issue 16): the base commit's benches on its code and this checkout's
benches on its code, alternately run by run (A B B A A B ...), so that a machine that slows
down or speeds up over the run weighs on both sides alike. Per figure: the median of each
side over all runs, the ratio head/base, PASS when it is <= 1.05.

Each side runs its own bench/ scripts through their command lines, in its own venv (made by
its own `make setup`, which also writes the bytecode), with its own AZEEC_CACHE_DIR:
  latency.py --runs 10            whole `azeec compile` of one sign (warm cache, and AZEEC_NO_CACHE=1)
  scaling.py --sizes 1000,10000   compile_source at N=1k and 10k in each mode (--repeat per run)
  size.py                         bytes, deterministic: once per side, compared for equality
Blender's route (blender_route.py) is left out: minutes per run, and its figure is Blender's.

    python bench/paired.py [--base d8da26c] [--base-dir DIR] [--rounds 3] [--repeat 3] [--keep]

Writes out/bench/paired.json. Exit 0 when every figure passes, 1 otherwise.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _base import base_checkout  # noqa: E402

BASE = "d8da26c"   # main after the house step (issue 16), where issue 17 starts
ROOT = Path(__file__).resolve().parent.parent
LIMIT = 1.05
SIZES = (1000, 10000)
MODES = ("linear", "cubic", "sample30")
LATENCY_RUNS = 10          # latency.py's minimum
SCALING_TIMEOUT_S = 120


def setup(root: Path) -> Path:
    """The side's venv, as its own Makefile makes it (a no-op when current)."""
    subprocess.run(["make", "-C", str(root), "--no-print-directory", "setup"], check=True,
                   stdout=subprocess.DEVNULL)
    return root / ".venv" / "bin" / "python"


def bench(root: Path, python: Path, script: str, args: list[str], out: Path, cache: Path) -> dict:
    """One run of one of the side's bench scripts; its JSON."""
    out.mkdir(parents=True, exist_ok=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith("AZEEC_") and k != "PYTHONPATH"}
    env.update(AZEEC_BENCH_OUT=str(out), AZEEC_BENCH_PY=str(python), AZEEC_CACHE_DIR=str(cache))
    proc = subprocess.run([str(python), str(root / "bench" / f"{script}.py"), *args], cwd=root, env=env,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{root}/bench/{script}.py exited {proc.returncode}:\n{proc.stderr[-2000:]}")
    return json.loads((out / f"{script}.json").read_text())


def timings(latency: dict, scaling: dict) -> dict[str, list[float]]:
    """The timing figures of one run, each a list of samples."""
    found = {"latency: one-sign `azeec compile`, wall": latency["whole_wall_all"],
             "latency: same, AZEEC_NO_CACHE=1 (median of its runs)": [latency["whole_wall_no_cache_s"]]}
    for mode, m in scaling["modes"].items():
        for row in m["rows"]:
            label = f"scaling {mode}: compile_source N={row['n']}"
            found[label] = row.get("runs_s") or [float("inf")]    # a timeout or crash is infinitely slow
    return found


def size_figures(size: dict) -> dict:
    return {"avatar_bytes": size["avatar_bytes"],
            **{f"{r['case']} | {r['mode']}": (r["glb_bytes"], r["keys"]) for r in size["rows"]}}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default=BASE, help=f"base commit (default {BASE}, where issue 17 starts)")
    ap.add_argument("--base-dir", type=Path, help="a checkout of the base to use instead of a temporary worktree")
    ap.add_argument("--rounds", type=int, default=3, help="runs per side, alternating (default 3)")
    ap.add_argument("--repeat", type=int, default=3, help="scaling.py --repeat: timed runs per N (default 3)")
    ap.add_argument("--keep", action="store_true", help="keep the temporary worktree and the runs' JSON")
    a = ap.parse_args()
    started = time.perf_counter()
    with base_checkout(ROOT, a.base, a.base_dir, "azeec-paired-", a.keep) as (base, work):
        roots = {"base": base, "head": ROOT}
        pythons = {side: setup(root) for side, root in roots.items()}
        print(f"base: {base}\nhead: {ROOT}\n{a.rounds} rounds, alternating; latency.py --runs {LATENCY_RUNS}, "
              f"scaling.py --sizes {','.join(map(str, SIZES))} --repeat {a.repeat}; size.py once per side; "
              f"blender_route.py skipped (Blender: minutes per run)", flush=True)
        samples: dict[str, dict[str, list[float]]] = {"base": {}, "head": {}}
        per_round: list[dict[str, dict[str, float]]] = []
        sizes = {}
        for r in range(a.rounds):
            order = ("base", "head") if r % 2 == 0 else ("head", "base")
            this_round: dict[str, dict[str, float]] = {}
            for side in order:
                root, python, out = roots[side], pythons[side], work / "out" / f"{r}-{side}"
                cache = work / f"cache-{side}"
                lat = bench(root, python, "latency", ["--runs", str(LATENCY_RUNS)], out, cache)
                sc = bench(root, python, "scaling", ["--sizes", ",".join(map(str, SIZES)), "--modes", ",".join(MODES),
                                                     "--repeat", str(a.repeat), "--timeout", str(SCALING_TIMEOUT_S)],
                           out, cache)
                if r == 0:
                    sizes[side] = size_figures(bench(root, python, "size", [], out, cache))
                this_round[side] = {}
                for label, xs in timings(lat, sc).items():
                    samples[side].setdefault(label, []).extend(xs)
                    this_round[side][label] = statistics.median(xs)
            per_round.append(this_round)
            print(f"  round {r + 1}/{a.rounds} ({' '.join(order)}) done, {time.perf_counter() - started:.0f} s",
                  flush=True)

        rows = []
        for label in samples["base"]:
            b, h = statistics.median(samples["base"][label]), statistics.median(samples["head"].get(label, [float("inf")]))
            rounds = [pr["head"][label] / pr["base"][label] for pr in per_round if label in pr["head"]]
            rows.append(dict(figure=label, base_median_s=b, head_median_s=h, ratio=h / b,
                             round_ratios=rounds, samples=len(samples["base"][label]), pass_=h / b <= LIMIT))
        width = max(len(r["figure"]) for r in rows)
        print(f"\n{'figure':{width}}  {'base':>9}  {'head':>9}  {'head/base':>9}  per round        result")
        for r in rows:
            print(f"{r['figure']:{width}}  {r['base_median_s'] * 1e3:7.1f}ms  {r['head_median_s'] * 1e3:7.1f}ms  "
                  f"{r['ratio']:9.3f}  {' '.join(f'{x:.3f}' for x in r['round_ratios']):15}  "
                  f"{'PASS' if r['pass_'] else 'MISS'}")
        size_same = sizes["base"] == sizes["head"]
        differ = sorted(k for k in set(sizes["base"]) | set(sizes["head"])
                        if sizes["base"].get(k) != sizes["head"].get(k))
        print(f"size.py (bytes and keys of {len(sizes['base'])} figures): "
              + ("the same on both sides: PASS" if size_same else f"DIFFER in {len(differ)}: {differ[:4]}"))
        print("blender_route.py: skipped (Blender keying + export takes minutes per run)")
        ok = all(r["pass_"] for r in rows) and size_same
        wall = time.perf_counter() - started
        report = dict(base=str(base), base_commit=a.base if not a.base_dir else None, head=str(ROOT),
                      rounds=a.rounds, limit=LIMIT, options=dict(latency_runs=LATENCY_RUNS, scaling_sizes=SIZES,
                                                                 scaling_repeat=a.repeat, modes=MODES),
                      figures=rows, size=dict(same=size_same, differing=differ, base=sizes["base"]),
                      skipped=["blender_route"], pass_=ok, wall_s=wall, loadavg=os.getloadavg())
        out = ROOT / "out" / "bench"
        out.mkdir(parents=True, exist_ok=True)
        (out / "paired.json").write_text(json.dumps(report, indent=2, default=str) + "\n")
        print(f"{'PASS' if ok else 'MISS'}: every figure within {LIMIT:.2f}x" if ok else
              f"MISS: {sum(not r['pass_'] for r in rows)} figures over {LIMIT:.2f}x" +
              ("" if size_same else ", sizes differ"))
        print(f"wrote {out / 'paired.json'} ({wall:.0f} s)")
        return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
