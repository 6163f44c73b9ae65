"""`make bench`: run every bench, print one table with the target beside each figure, write
out/bench/results.json (and one JSON per bench beside it). Targets are reported, never asserted:
the exit status is 0 whatever the figures (1 only if a bench itself crashed).

    .venv/bin/python bench/run_all.py [--quick] [--skip-blender] [--scaling-timeout 120]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
import traceback
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import batch  # noqa: E402
import blender_route  # noqa: E402
import check  # noqa: E402
import latency  # noqa: E402
import memory  # noqa: E402
import scaling  # noqa: E402
import size  # noqa: E402
from _pipeline import OUT, PY, fmt_s, machine, median, save, wall  # noqa: E402


HOST_RUNS = 10


def host_speed(runs: int = HOST_RUNS) -> float | None:
    """`python -c "import numpy"`'s wall median, no target: the floor every one-process figure
    stands on, to tell a slow host (shared cores) from a slower azeec. Quiet, this host took
    ~75-90 ms; the one-sign figures move with it. None if it could not be run."""
    try:
        return median(wall([str(PY), "-c", "import numpy"], runs))
    except (OSError, subprocess.CalledProcessError):
        return None


def verdict(ok) -> str:
    return "-" if ok is None else ("PASS" if ok else "MISS")


def summary(results: dict) -> list[tuple[str, str, str, str]]:
    rows = []
    host = results.get("host")
    if isinstance(host, dict):
        rows.append(("host: `python -c \"import numpy\"`, start / end",
                     " / ".join(fmt_s(host[k]) if host[k] is not None else "failed" for k in ("start", "end") if k in host),
                     "(context)", ""))
    lat = results.get("latency")
    if isinstance(lat, dict) and "whole_wall_s" in lat:
        rows.append(("one-sign `azeec compile`, wall median", fmt_s(lat["whole_wall_s"]), f"<= {latency.TARGET_S * 1000:g} ms",
                     verdict(lat["pass"])))
    sc = results.get("scaling")
    if isinstance(sc, dict) and "modes" in sc:
        for mode, m in sc["modes"].items():
            ratio, first = m.get("ratio_10k_1k"), m.get("ratio_10k_1k_first_runs")
            rows.append((f"scaling {mode}: 10k/1k cost ratio",
                         (f"{ratio:.1f}x (1st runs {first:.1f}x)" if first else f"{ratio:.1f}x") if ratio
                         else "did not finish", f"<= {scaling.TARGET_RATIO:g}x", verdict(m.get("pass_ratio"))))
            r = m.get("rate_at_largest")
            if r:
                rows.append((f"scaling {mode}: rule applications/s (N={r['n']})",
                             f"{r['rate_per_s']:,.0f}/s (1st run {r['first_run_rate_per_s']:,.0f})",
                             f">= {scaling.TARGET_RATE:,.0f}/s at N={max(sc['sizes']):,}", verdict(m.get("pass_rate"))))
    ba = results.get("batch")
    if isinstance(ba, dict) and "files_per_s" in ba:
        for way, rate in ba["files_per_s"].items():
            rows.append((f"{ba['files']} one-sign files, {way}", f"{rate:.1f} files/s" if rate else "failed",
                         f">= {batch.TARGET_FILES_PER_S:g} files/s" if way == "-j 1" else "",
                         verdict(ba["pass_"]) if way == "-j 1" else ""))
    me = results.get("memory")
    if isinstance(me, dict) and "rows" in me:
        for r in me["rows"]:
            judged = r["n"] == max(me["sizes"])
            rows.append((f"peak RSS, N={r['n']:,}, {r['mode']}",
                         f"{r['maxrss_mb']:.0f} MB" if "maxrss_mb" in r else r["error"][:22],
                         f"<= {memory.TARGET_MB:g} MB" if judged else "",
                         verdict("maxrss_mb" in r and r["maxrss_mb"] <= memory.TARGET_MB) if judged else ""))
    ch = results.get("check")
    if isinstance(ch, dict) and "wall_s" in ch:
        rows.append((f"`azeec check`, {ch['n']:,} unknown signs", fmt_s(ch["wall_s"]), f"<= {check.TARGET_S:g} s",
                     verdict(ch["pass_"])))
    sz = results.get("size")
    if isinstance(sz, dict) and "bytes_per_s" in sz:
        rows.append(("animation bytes per s of signing, default", f"{sz['bytes_per_s']:,.0f} B/s", "<= 4,096 B/s",
                     verdict(sz["pass_"])))
        rows.append(("avatar bytes", f"{sz['avatar_bytes']:,} B", "", ""))
    bl = results.get("blender_route")
    if isinstance(bl, dict):
        if "speedup_min" in bl:
            for r in bl["rows"]:
                for route, b in r.get("routes", {}).items():
                    judged = route in bl.get("judged", ())
                    rows.append((f"speed-up over Blender, {r['content']}, {route}", f"{b['speedup']:.1f}x",
                                 f">= {blender_route.TARGET_SPEEDUP:g}x" if judged else "",
                                 verdict(b["speedup"] >= blender_route.TARGET_SPEEDUP) if judged else ""))
        else:
            why = next((r.get("blender") for r in bl.get("rows", []) if isinstance(r.get("blender"), str)),
                       bl.get("bpy", "skipped"))
            rows.append(("speed-up over Blender keying + export", str(why)[:60], ">= 10x", "-"))
    for name, value in results.items():
        if isinstance(value, str):
            rows.append((name, value[:60], "", "ERROR"))
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer runs; scaling up to N=1000, memory at N=10,000")
    ap.add_argument("--skip-blender", action="store_true")
    ap.add_argument("--scaling-timeout", type=float, default=120, help="seconds per N and run (default 120)")
    a = ap.parse_args()
    runs = 10 if a.quick else 15
    sizes = (10, 100, 1000) if a.quick else scaling.SIZES
    started = time.perf_counter()
    results: dict = {}
    jobs = [("latency", lambda: latency.run(runs), latency.table),
            ("scaling", lambda: scaling.run(sizes, a.scaling_timeout), scaling.table),
            ("size", lambda: size.run(), size.table),
            ("batch", lambda: batch.run(rounds=1 if a.quick else 3), batch.table),
            ("check", lambda: check.run(runs=1 if a.quick else 3), check.table),
            ("memory", lambda: memory.run((10000,) if a.quick else memory.SIZES), memory.table)]
    if not a.skip_blender:
        jobs.append(("blender_route", lambda: blender_route.run(2 if a.quick else 3), blender_route.table))
    crashed = False
    results["host"] = {"start": host_speed()}
    for name, fn, table in jobs:
        print(f"== {name} ...", file=sys.stderr, flush=True)
        try:
            results[name] = fn()
            save(name, results[name])
            print(table(results[name]), flush=True)
        except Exception:
            crashed = True
            results[name] = f"crashed: {traceback.format_exc().strip().splitlines()[-1]}"
            traceback.print_exc()
        print(flush=True)
    results["host"]["end"] = host_speed()
    if a.skip_blender:
        results["blender_route"] = {"bpy": "skipped: --skip-blender", "rows": []}
    rows = summary(results)
    width = max(len(r[0]) for r in rows)
    print(f"{'azeec bench':{width}}  {'measured':>22}  {'target':>24}  result")
    for what, got, target, ok in rows:
        print(f"{what:{width}}  {got:>22}  {target:>24}  {ok}")
    results["summary"] = [dict(zip(("figure", "measured", "target", "result"), r)) for r in rows]
    results["machine"] = machine()
    results["bench_wall_s"] = time.perf_counter() - started
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / "results.json"
    path.write_text(json.dumps(results, indent=2, default=str) + "\n")
    print(f"wrote {path} ({results['bench_wall_s']:.0f} s)")
    return 1 if crashed else 0


if __name__ == "__main__":
    raise SystemExit(main())
