"""Scaling of an in-process compile with the number of facial-rule applications (issue 7, item 2).

For each N a fresh process (so peak memory does not mix) generates an utterance file with N
applications of the library's facial rules (single and nested), warms up with a one-sign compile
(grammar, templates, avatar code paths), then times compile_source (with export) stage by stage
with perf_counter, REPEAT times in that process. The figures are the median run (stages: each
stage's median); the first run, which also pays for the process's heap growing to its peak, is
reported beside it. Peak memory is the process's max RSS (getrusage), plus tracemalloc's peak of
Python allocations in a separate, untimed run (tracemalloc slows Python code down).

Three modes: the default (adaptive LINEAR keys), `--interpolation cubic` (CUBICSPLINE) and
`--sample 30`; an N that takes longer than --timeout is reported as a miss and larger Ns of
that mode are skipped.

    .venv/bin/python bench/scaling.py [--sizes 10,100,1000,10000] [--timeout 300] [--modes linear,cubic,sample30] [--repeat 3]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _pipeline import PY, fmt_s, machine, run_json, save  # noqa: E402

SIZES = (10, 100, 1000, 10000)
TARGET_RATIO = 11.0          # 10,000 applications cost at most 11x what 1,000 cost
TARGET_RATE = 8000.0         # rule applications per second, in-process, at 10,000
REPEAT = 3                   # timed runs per N, in one process

CHILD = r"""
import json, resource, statistics, sys, time, tracemalloc
sys.path.insert(0, sys.argv[1])
from _pipeline import ONE_SIGN, generate, run_stages
from azeec.compiler import compile_source, Options
n, mode, rules, repeat = int(sys.argv[2]), sys.argv[3], json.loads(sys.argv[4]), int(sys.argv[5])
mode_arg = sys.argv[6] if len(sys.argv) > 6 else ""
options = (Options(interpolation="cubic") if mode_arg == "cubic" else
           Options(sample_fps=float(mode_arg)) if mode_arg else Options())
text = generate(n, rules)
compile_source(ONE_SIGN, "warmup.azee", options)         # warm caches: grammars, modules
rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
if mode == "time":
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        stages, info = run_stages(text, f"gen{n}.azee", options)
        runs.append((time.perf_counter() - t0, stages))
        info.pop("_glb")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    totals = [t for t, _ in runs]
    stages = {k: statistics.median(s[k] for _, s in runs) for k in runs[0][1]}
    print(json.dumps(dict(n=n, total_s=statistics.median(totals), first_s=totals[0], runs_s=totals,
                          stages_s=stages, info=info, maxrss_kb=rss, maxrss_before_kb=rss0, source_bytes=len(text))))
else:
    tracemalloc.start()
    compile_source(text, f"gen{n}.azee", options)
    cur, peak = tracemalloc.get_traced_memory()
    print(json.dumps(dict(n=n, tracemalloc_peak_bytes=peak)))
"""


MODES = {"linear": (), "cubic": ("cubic",), "sample30": ("30",)}   # the default, --interpolation cubic, --sample 30


def one(n: int, timeout: float, rules: list[str], mode: str, repeat: int = REPEAT) -> dict:
    bench = str(Path(__file__).resolve().parent)
    args = [str(PY), "-c", CHILD, bench, str(n), "time", json.dumps(rules), str(repeat), *MODES[mode]]
    try:
        row = run_json(args, timeout=timeout * repeat)
    except subprocess.TimeoutExpired:
        return dict(n=n, mode=mode, error=f"timed out after {timeout:g} s")
    except Exception as exc:   # crash: report it, keep going
        return dict(n=n, mode=mode, error=f"{type(exc).__name__}: {str(exc)[-300:]}")
    row["mode"] = mode
    if row["total_s"] * 2 < timeout and row["total_s"] < 60:   # tracemalloc run: untimed, slower
        args[5] = "mem"
        try:
            row.update(run_json(args[:7] + ["1"] + args[8:], timeout=timeout))
        except Exception as exc:
            row["tracemalloc_error"] = f"{type(exc).__name__}: {str(exc)[-200:]}"
    row["per_block_s"] = row["total_s"] / n
    row["rate_per_s"] = n / row["total_s"]
    return row


def summarise(rows: list[dict], sizes) -> dict:
    by_n = {r["n"]: r for r in rows}
    out = {}
    big, small = by_n.get(10000), by_n.get(1000)
    if big and small:
        if "total_s" in big and "total_s" in small:
            out["ratio_10k_1k"] = big["total_s"] / small["total_s"]
            out["pass_ratio"] = out["ratio_10k_1k"] <= TARGET_RATIO
            out["ratio_10k_1k_first_runs"] = big["first_s"] / small["first_s"]
        else:
            out["ratio_10k_1k"], out["pass_ratio"] = None, False
    for a, b in zip(rows, rows[1:]):
        if "total_s" in a and "total_s" in b:
            b["growth_vs_previous"] = b["total_s"] / a["total_s"]
            b["stage_growth"] = {k: b["stages_s"][k] / a["stages_s"][k] for k in b["stages_s"]
                                 if a["stages_s"].get(k)}
    timed = [r for r in rows if "rate_per_s" in r]
    if timed:
        last = max(timed, key=lambda r: r["n"])
        out["rate_at_largest"] = dict(n=last["n"], rate_per_s=last["rate_per_s"],
                                      first_run_rate_per_s=last["n"] / last["first_s"])
        # judged at the largest N (fixed costs amortised, growth included); a timeout is a miss
        out["pass_rate"] = last["rate_per_s"] >= TARGET_RATE and last["n"] == max(sizes)
    return out


def run(sizes=SIZES, timeout: float = 300, modes=("linear", "cubic", "sample30"), repeat: int = REPEAT) -> dict:
    from _pipeline import facial_rules
    rules = facial_rules()
    data = dict(machine=machine(), sizes=list(sizes), rules=rules, timeout_s=timeout, target_ratio=TARGET_RATIO,
                target_rate=TARGET_RATE, repeat=repeat, modes={})
    for mode in modes:
        rows = []
        for n in sizes:
            if rows and "error" in rows[-1]:
                rows.append(dict(n=n, mode=mode, error=f"skipped: N={rows[-1]['n']} did not finish"))
                continue
            rows.append(one(n, timeout, rules, mode, repeat))
        data["modes"][mode] = dict(rows=rows, **summarise(rows, sizes))
    return data


STAGES = ("parse", "resolve", "schedule", "keys", "avatar load", "export")


def table(d: dict) -> str:
    head = f"  {'N':>6} {'total':>10} {'1st run':>10} {'per block':>10} {'rules/s':>9} {'growth':>7} {'maxRSS':>8} {'py peak':>8}  " + \
        " ".join(f"{s[:8]:>9}" for s in STAGES)
    lines = [f"scaling: compile_source with export, N applications of {len(d['rules'])} facial rules "
             f"(median of {d.get('repeat', 1)} runs in one warm process; 1st run beside it)"]
    for mode, m in d["modes"].items():
        lines += [f" mode {mode}:", head]
        for r in m["rows"]:
            if "error" in r:
                lines.append(f"  {r['n']:>6} {r['error']}")
                continue
            peak = r.get("tracemalloc_peak_bytes")
            lines.append(
                f"  {r['n']:>6} {fmt_s(r['total_s']):>10} {fmt_s(r.get('first_s')):>10} {r['per_block_s'] * 1e3:>8.3f}ms {r['rate_per_s']:>9.0f} "
                f"{r.get('growth_vs_previous', 0):>6.1f}x {r['maxrss_kb'] / 1024:>6.0f}MB "
                f"{(f'{peak / 2**20:.0f}MB' if peak else '-'):>8}  "
                + " ".join(f"{fmt_s(r['stages_s'].get(s)):>9}" for s in STAGES))
        if "ratio_10k_1k" in m:
            ratio = f"{m['ratio_10k_1k']:.1f}x" if m["ratio_10k_1k"] else "n/a (did not finish)"
            first = m.get("ratio_10k_1k_first_runs")
            lines.append(f"  10k/1k cost ratio {ratio} (target <= {TARGET_RATIO:g}x): "
                         f"{'PASS' if m.get('pass_ratio') else 'MISS'}"
                         + (f"; first runs {first:.1f}x" if first else ""))
        if "rate_at_largest" in m:
            r = m["rate_at_largest"]
            lines.append(f"  rate at N={r['n']}: {r['rate_per_s']:.0f} rule applications/s "
                         f"(target >= {TARGET_RATE:g} at N={max(d['sizes'])}): {'PASS' if m['pass_rate'] else 'MISS'}"
                         f"; first run {r['first_run_rate_per_s']:.0f}/s")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)))
    ap.add_argument("--timeout", type=float, default=300, help="seconds per N before it counts as a miss")
    ap.add_argument("--modes", default="linear,cubic,sample30")
    ap.add_argument("--repeat", type=int, default=REPEAT, help="timed runs per N in one process (median reported)")
    a = ap.parse_args()
    d = run(tuple(int(x) for x in a.sizes.split(",")), a.timeout, tuple(a.modes.split(",")), a.repeat)
    print(table(d))
    print(f"wrote {save('scaling', d)}")


if __name__ == "__main__":
    main()
