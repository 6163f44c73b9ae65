"""`azeec check` of a file with many warnings (issue 17): N utterances, each signing a
different unknown sign, so every line gets a W101 with a suggestion and a quoted line.
Diagnostics should cost time linear in their number: a suggestion computed once per name,
the source's lines indexed once. Wall clock of the command as a user runs it (stderr to a
file), median of --runs; the warning count is checked, so a run that printed nothing fails.

    .venv/bin/python bench/check.py [--n 8000] [--runs 3]
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _pipeline import AZEEC, fmt_s, machine, median, save, unknown_signs  # noqa: E402

N = 8000
TARGET_S = 1.0


def run(n: int = N, runs: int = 3) -> dict:
    walls, counts = [], []
    with tempfile.TemporaryDirectory(prefix="azeec-bench-check-") as tmp:
        src = Path(tmp) / "unknown.azee"
        src.write_text(unknown_signs(n))
        log = Path(tmp) / "stderr.txt"
        for _ in range(runs):
            with open(log, "wb") as err:
                start = time.perf_counter()
                proc = subprocess.run([str(AZEEC), "check", str(src)], stdout=subprocess.DEVNULL, stderr=err)
                walls.append(time.perf_counter() - start)
            if proc.returncode != 0:
                raise RuntimeError(f"azeec check exited {proc.returncode}")
            counts.append(log.read_text("utf-8", "replace").count("warning[W101]"))
    data = dict(machine=machine(), n=n, runs=runs, target_s=TARGET_S, wall_s=median(walls), walls_s=walls,
                warnings=counts, per_warning_us=median(walls) / n * 1e6)
    data["pass_"] = data["wall_s"] <= TARGET_S and all(c == n for c in counts)
    return data


def table(d: dict) -> str:
    ok = all(c == d["n"] for c in d["warnings"])
    return (f"`azeec check` of {d['n']:,} unknown signs (a W101 with a suggestion each), median of {d['runs']}: "
            f"{fmt_s(d['wall_s'])} ({d['per_warning_us']:.0f} µs per warning; "
            f"{'all' if ok else 'NOT all'} {d['n']:,} warnings printed) — target <= {d['target_s']:g} s: "
            f"{'PASS' if d['pass_'] else 'MISS'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=N)
    ap.add_argument("--runs", type=int, default=3)
    a = ap.parse_args()
    d = run(a.n, a.runs)
    print(table(d))
    print(f"wrote {save('check', d)}")


if __name__ == "__main__":
    main()
