"""`azeec check` of a file with many diagnostics (issue 17): N utterances, by default each
signing a different unknown sign, so every line gets a W101 with a suggestion and a quoted
line (`--family` picks another of bench/_inputs.py: unknown rules, unknown morphs, manual
constraints, clamped morphs; the target is judged on unknown signs).
Diagnostics should cost time linear in their number: a suggestion computed once per name,
the source's lines indexed once. Wall clock of the command as a user runs it (stderr to a
file), median of --runs; the warning count is checked, so a run that printed nothing fails.

    .venv/bin/python bench/check.py [--n 8000] [--runs 3] [--family unknown-signs]
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _inputs import FAMILIES  # noqa: E402
from _pipeline import AZEEC, fmt_s, machine, median, save  # noqa: E402

N = 8000
TARGET_S = 1.0
# the diagnostic each family puts on every line, and the exit status check gives for it
EXPECTED = {"unknown-signs": ("warning[W101]", 0), "unknown-rules": ("error[E101]", 1),
            "unknown-morphs": ("error[E106]", 1), "manual-constraints": ("warning[W102]", 0),
            "clamped-morphs": ("warning[W201]", 0)}


def run(n: int = N, runs: int = 3, family: str = "unknown-signs") -> dict:
    walls, counts = [], []
    with tempfile.TemporaryDirectory(prefix="azeec-bench-check-") as tmp:
        src = Path(tmp) / "unknown.azee"
        src.write_text(FAMILIES[family](n))
        label, status = EXPECTED[family]
        log = Path(tmp) / "stderr.txt"
        for _ in range(runs):
            with open(log, "wb") as err:
                start = time.perf_counter()
                proc = subprocess.run([str(AZEEC), "check", str(src)], stdout=subprocess.DEVNULL, stderr=err)
                walls.append(time.perf_counter() - start)
            if proc.returncode != status:
                raise RuntimeError(f"azeec check exited {proc.returncode}, not {status}")
            counts.append(log.read_text("utf-8", "replace").count(label))
    data = dict(machine=machine(), n=n, runs=runs, family=family, diagnostic=label, target_s=TARGET_S,
                wall_s=median(walls), walls_s=walls, warnings=counts, per_warning_us=median(walls) / n * 1e6)
    data["pass_"] = data["wall_s"] <= TARGET_S and all(c == n for c in counts) and family == "unknown-signs"
    return data


def table(d: dict) -> str:
    ok = all(c == d["n"] for c in d["warnings"])
    judged = d["family"] == "unknown-signs"
    return (f"`azeec check` of {d['n']:,} lines of {d['family']} (a {d['diagnostic']} each), median of {d['runs']}: "
            f"{fmt_s(d['wall_s'])} ({d['per_warning_us']:.0f} µs per diagnostic; "
            f"{'all' if ok else 'NOT all'} {d['n']:,} printed)"
            + (f" — target <= {d['target_s']:g} s: {'PASS' if d['pass_'] else 'MISS'}" if judged else ""))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=N)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--family", choices=sorted(FAMILIES), default="unknown-signs")
    a = ap.parse_args()
    d = run(a.n, a.runs, a.family)
    print(table(d))
    print(f"wrote {save('check' if a.family == 'unknown-signs' else f'check-{a.family}', d)}")


if __name__ == "__main__":
    main()
