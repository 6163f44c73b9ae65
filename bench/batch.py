"""Corpus throughput (issue 17): 100 one-sign files compiled in one `azeec compile A B ... -d
OUT` run, with `-j 1` and `-j 2`, against the same files compiled one process each (the
way a Makefile without batches runs azeec). Wall clock of each run as a user runs it; the
rounds alternate the three ways (j1, j2, one by one, then reversed), and the figure is the
median files/s. Every run must write all its files: one that does not is a failure.

    .venv/bin/python bench/batch.py [--files 100] [--rounds 3]
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _pipeline import AZEEC, ONE_SIGN, machine, median, save  # noqa: E402

FILES = 100
TARGET_FILES_PER_S = 40.0     # with -j 1


def _timed(args: list[str], out: Path, expected: int) -> float:
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir()
    start = time.perf_counter()
    proc = subprocess.run(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - start
    written = len(list(out.glob("*.glb")))
    if proc.returncode != 0 or written != expected:
        raise RuntimeError(f"`{' '.join(args[:3])} ...` exited {proc.returncode}, wrote {written} of {expected}: "
                           f"{proc.stderr.strip()[-400:]}")
    return wall


def run(files: int = FILES, rounds: int = 3) -> dict:
    with tempfile.TemporaryDirectory(prefix="azeec-bench-batch-") as tmp:
        work = Path(tmp)
        inputs = []
        for i in range(files):
            path = work / f"sign{i:03}.azee"
            path.write_text(ONE_SIGN)
            inputs.append(str(path))
        out = work / "out"
        ways = {
            "-j 1": lambda: _timed([str(AZEEC), "compile", *inputs, "-d", str(out), "-j", "1", "--no-progress"],
                                   out, files),
            "-j 2": lambda: _timed([str(AZEEC), "compile", *inputs, "-d", str(out), "-j", "2", "--no-progress"],
                                   out, files),
            "one process per file": lambda: sum(
                _timed([str(AZEEC), "compile", src, "-o", str(out) + "/"], out, 1) for src in inputs[:20]) * files / 20,
        }
        walls: dict[str, list[float]] = {k: [] for k in ways}
        for r in range(rounds):
            for name in (list(ways) if r % 2 == 0 else list(reversed(ways))):
                try:
                    walls[name].append(ways[name]())
                except RuntimeError as exc:
                    walls[name].append(float("nan"))
                    print(f"batch {name}: {exc}", file=sys.stderr)
    rates = {k: (files / median(v) if v and all(x == x for x in v) else None) for k, v in walls.items()}
    data = dict(machine=machine(), files=files, rounds=rounds, target_files_per_s=TARGET_FILES_PER_S,
                walls_s=walls, files_per_s=rates,
                note="one process per file: 20 of the files, scaled to all")
    data["pass_"] = bool(rates["-j 1"] and rates["-j 1"] >= TARGET_FILES_PER_S)
    return data


def table(d: dict) -> str:
    lines = [f"batch: {d['files']} one-sign files, wall as a user runs it, median of {d['rounds']} alternating rounds"]
    for name, rate in d["files_per_s"].items():
        lines.append(f"  {name:22} " + (f"{rate:7.1f} files/s" if rate else "    failed (see stderr)"))
    lines.append(f"  -j 1 target >= {d['target_files_per_s']:g} files/s: {'PASS' if d['pass_'] else 'MISS'}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--files", type=int, default=FILES)
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args()
    d = run(a.files, a.rounds)
    print(table(d))
    print(f"wrote {save('batch', d)}")


if __name__ == "__main__":
    main()
