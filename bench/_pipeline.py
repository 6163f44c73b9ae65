"""Shared helpers for the bench scripts (not a test module; never collected by pytest).

`run_stages` runs `azeec.compiler.compile_source` with a clock that times each stage
(perf_counter). `verify_stages` checks that the timed run gives the same bytes as an
untimed one.
"""
from __future__ import annotations

import contextlib
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "bench"
OUT = Path(os.environ.get("AZEEC_BENCH_OUT", ROOT / "out" / "bench"))
PY = Path(os.environ.get("AZEEC_BENCH_PY", ROOT / ".venv" / "bin" / "python"))
AZEEC = PY.parent / "azeec"
ONE_SIGN = "big-threatening(hot())\n"

# (label, azee source, rule applications); used by the generators below.
PATTERN = (
    ("big-threatening(hot())", 1),
    ("no-worries(hot())", 1),
    ("big-threatening(no-worries(hot()))", 2),
)


def facial_rules() -> list[str]:
    """The library's facial rules: rules whose only required parameter is the signed content
    and whose application `rule(hot())` puts at least one face block in the score."""
    from azeec.compiler import compile_source
    from azeec.data.library import load_library
    found = []
    for name, rule in sorted(load_library().rules.items()):
        required = [p for p in rule.params if p.default is None]
        if len(rule.params) < 1 or len(required) != 1 or required[0] is not rule.params[0]:
            continue
        try:
            score = compile_source(f"{name}(hot())\n", "probe.azee", export=False).score
        except Exception:
            continue
        if score.face_blocks():
            found.append(name)
    return found


def generate(n: int, rules: list[str] | None = None) -> str:
    """An utterance file with exactly n facial-rule applications: single and nested
    applications of every rule in the library, one utterance per line."""
    rules = rules or ["big-threatening", "no-worries"]
    lines, count, i = [], 0, 0
    while count < n:
        a, b = rules[i % len(rules)], rules[(i + 1) % len(rules)]
        if i % 3 == 2 and n - count >= 2:
            lines.append(f"{a}({b}(hot()))")
            count += 2
        else:
            lines.append(f"{a}(hot())")
            count += 1
        i += 1
    return "\n".join(lines) + "\n"


def unknown_signs(n: int) -> str:
    """n utterances, each a facial rule over a different sign the lexicon does not have
    (names near real ones, so each warning carries a suggestion)."""
    rules = ("big-threatening", "no-worries")
    return "".join(f"{rules[i % 2]}(hotx{i}())\n" for i in range(n))


def median(xs):
    return statistics.median(xs) if xs else None


GRAMMAR = "parse > grammar build (Lark)"


class StageClock:
    """compile_source's `clock`: the seconds each stage took. Time is exclusive: a stage
    timed inside another is keyed "outer > inner" and taken out of the outer one."""

    def __init__(self):
        self.times: dict[str, float] = {}
        self.stack: list[str] = []

    @contextlib.contextmanager
    def __call__(self, stage: str):
        key = f"{self.stack[-1]} > {stage}" if self.stack else stage
        self.stack.append(key)
        start = time.perf_counter()
        try:
            yield
        finally:
            elapsed = time.perf_counter() - start
            self.stack.pop()
            self.times[key] = self.times.get(key, 0.0) + elapsed
            if self.stack:
                self.times[self.stack[-1]] -= elapsed


def run_stages(text: str, file: str, options=None, output: Path | None = None) -> tuple[dict, dict]:
    """One real compile_source run, split by stage, with the collector paused as the
    command line runs it; returns (seconds per stage, info).
    The grammar's tables are built first, as the parse would build them the first time in a
    process (GRAMMAR); "compile_source (rest)" is compile_source's own time outside the stages."""
    from azeec.base.limits import collector_paused
    from azeec.base.output import write_atomic
    from azeec.compiler import Options, compile_source
    from azeec.language.parse import detect_notation
    try:
        from azeec.language.lalr import parser
    except ImportError:                      # before lalr.py (7a85e2c and older): for paired runs
        from azeec.language.parse import parser
    options = options or Options()
    clock = StageClock()
    start = time.perf_counter()
    with clock(GRAMMAR):
        parser(detect_notation(text) if options.notation == "auto" else options.notation)
    with collector_paused():                 # as `azeec` runs it (limits.run_deep)
        result = compile_source(text, file, options, clock=clock)
    total = time.perf_counter() - start
    times = dict(clock.times)
    times["compile_source (rest)"] = total - sum(times.values())
    if output is not None:
        start = time.perf_counter()
        write_atomic(output, result.glb)
        times["write"] = time.perf_counter() - start
    info = dict(glb_bytes=len(result.glb), duration=result.score.duration, keys=int(result.keyframes.count),
                morphs=len(result.keyframes.morphs), blocks=len(result.score.face_blocks()),
                compile_source_s=total)
    return times, info | {"_glb": result.glb}


def verify_stages(text: str = ONE_SIGN, file: str = "one.azee") -> bool:
    """The instrumented run gives the same bytes as a plain compile_source."""
    from azeec.compiler import compile_source
    _, info = run_stages(text, file)
    return info["_glb"] == compile_source(text, file).glb


def run_json(args: list[str], timeout: float = 900, **kw) -> dict:
    """Run a child that prints one JSON object on its last stdout line."""
    proc = subprocess.run(args, capture_output=True, text=True, timeout=timeout, **kw)
    if proc.returncode != 0:
        raise RuntimeError(f"child exited {proc.returncode}: {proc.stderr.strip()[-1500:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def wall(args: list[str], runs: int, **kw) -> list[float]:
    out = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, **kw)
        out.append(time.perf_counter() - start)
    return out


def save(name: str, data: dict) -> Path:
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / f"{name}.json"
    path.write_text(json.dumps(data, indent=2, default=str) + "\n")
    return path


def machine() -> dict:
    return dict(python=sys.version.split()[0], cpus=os.cpu_count(), loadavg=os.getloadavg(),
                time=time.strftime("%Y-%m-%dT%H:%M:%S"))


def fmt_s(x) -> str:
    if x is None:
        return "-"
    return f"{x * 1000:.1f} ms" if x < 1 else f"{x:.2f} s"
