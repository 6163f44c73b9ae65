"""Peak memory of a big compile (issue 17): `azeec compile` of generated utterances of 10,000
and 100,000 facial-rule applications, in each mode (the default adaptive LINEAR keys,
`--interpolation cubic`, `--sample 30`), as a user runs it: the peak resident set of the
process (its rusage from wait4), with the wall clock and the output's size beside it.
One run per figure (memory moves far less than time between runs).

    .venv/bin/python bench/memory.py [--sizes 10000,100000] [--modes linear,cubic,sample30] [--timeout 600]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _pipeline import AZEEC, facial_rules, fmt_s, generate, machine, save  # noqa: E402

SIZES = (10000, 100000)
MODES = {"linear": [], "cubic": ["--interpolation", "cubic"], "sample30": ["--sample", "30"]}
TARGET_MB = 600.0            # at 100,000, every mode


def peak(args: list[str], timeout: float) -> dict:
    """Run one command; its exit status, wall clock and peak RSS (MB)."""
    start = time.perf_counter()
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = start + timeout
    while True:
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            break
        if time.perf_counter() > deadline:
            proc.kill()
            os.wait4(proc.pid, 0)
            return dict(error=f"timed out after {timeout:g} s")
        time.sleep(0.02)
    wall = time.perf_counter() - start
    stderr = proc.stderr.read().decode("utf-8", "replace") if proc.stderr else ""
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        return dict(error=f"exited {code}: {stderr.strip()[-300:]}")
    return dict(wall_s=wall, maxrss_mb=usage.ru_maxrss / 1024)


def run(sizes=SIZES, modes=tuple(MODES), timeout: float = 600) -> dict:
    rules = facial_rules()
    rows = []
    with tempfile.TemporaryDirectory(prefix="azeec-bench-memory-") as tmp:
        work = Path(tmp)
        for n in sizes:
            src = work / f"gen{n}.azee"
            src.write_text(generate(n, rules))
            for mode in modes:
                out = work / f"gen{n}-{mode}.glb"
                row = dict(n=n, mode=mode, **peak([str(AZEEC), "compile", str(src), "-o", str(out), "-q",
                                                   *MODES[mode]], timeout))
                if out.exists():
                    row["glb_bytes"] = out.stat().st_size
                    out.unlink()
                rows.append(row)
                print(f"  memory N={n} {mode}: {row}", file=sys.stderr, flush=True)
    judged = [r for r in rows if r["n"] == max(sizes)]
    data = dict(machine=machine(), sizes=list(sizes), target_mb=TARGET_MB, rows=rows)
    data["worst_mb_at_largest"] = max((r.get("maxrss_mb", float("inf")) for r in judged), default=None)
    data["pass_"] = max(sizes) >= 100000 and data["worst_mb_at_largest"] <= TARGET_MB
    return data


def table(d: dict) -> str:
    lines = ["peak memory of `azeec compile` (max RSS of the process, one run each)",
             f"  {'N':>7} {'mode':9} {'peak RSS':>9} {'wall':>9} {'output':>12}"]
    for r in d["rows"]:
        if "error" in r:
            lines.append(f"  {r['n']:>7} {r['mode']:9} {r['error']}")
            continue
        lines.append(f"  {r['n']:>7} {r['mode']:9} {r['maxrss_mb']:7.0f}MB {fmt_s(r['wall_s']):>9} "
                     f"{r.get('glb_bytes', 0):>10,} B")
    lines.append(f"  worst at N={max(d['sizes']):,}: {d['worst_mb_at_largest']:.0f} MB "
                 f"(target <= {d['target_mb']:g} MB in every mode at 100,000): {'PASS' if d['pass_'] else 'MISS'}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)))
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--timeout", type=float, default=600)
    a = ap.parse_args()
    d = run(tuple(int(x) for x in a.sizes.split(",")), tuple(a.modes.split(",")), a.timeout)
    print(table(d))
    print(f"wrote {save('memory', d)}")


if __name__ == "__main__":
    main()
