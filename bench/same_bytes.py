"""Same bytes as the base commit (issues 16 and 17): run azeec's command line from the base commit
(default d8da26c, where issue 17 starts) and from this checkout on the same generated
cases, and compare exit code, stdout, stderr and every file left behind, byte for byte.

Both sides are driven only through `python -m azeec` (PYTHONPATH = the side's checkout, the
same interpreter), so the script holds across any restructure of the package. Each case runs
in one directory, base first, then wiped and run again for this checkout: inputs sit at the
same relative paths and the same absolute ones, and nothing is normalised. Each side has its
own fresh AZEEC_CACHE_DIR, with AZEEC_NO_CACHE=1. The cases (all from the base's files, plus
any .azee only this checkout has):

  compile   every .azee under examples/ and tests/ x {default, --interpolation cubic,
            --sample 30, --emit-score, -o .gltf, --blinks, view --static}
  commands  check, fmt --to vertical / functional on every .azee; --help of every command
  library   rules, rules --check, morphs
  avatars   the built-in avatar's file and the test avatars (tests/avatars/*.glb and those
            tests/avatars/builders.py builds): compile under each profile and a --profile-file,
            avatar-check (text, --json, each profile)
  plot      plot on every third .azee (PNG bytes), when the interpreter has matplotlib
  mutations per .azee: a character deleted at 8 places in the code, a named argument
            duplicated, the first rule name and morph id misspelt, parentheses unbalanced
            both ways, a BOM; an empty file and a lone BOM. `check` takes many files and
            reports each: one case checks all of a file's mutations (so ~14x fewer processes),
            and the mutations of 4 files (SINGLE_MUTATIONS) and of the .rules.azee files run
            one per process, each with its own exit code
  known-bad every input of tests/test_diagnostics.py's CASES table, and usage errors

    python bench/same_bytes.py [--base d8da26c] [--base-dir DIR] [--keep] [--jobs 2] [-k TEXT]

Exit 0 when every case matches, 1 when one differs (the first difference of each is printed).
A case whose only differences are the changes issue 17 asks for (PERMITTED: compile and
check's new batch options in their --help and usage, check's summary line after several
files) is counted apart as permitted; --strict counts it as differing.
"""
from __future__ import annotations

import argparse
import ast
import concurrent.futures
import os
import re
import resource
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _base import base_checkout  # noqa: E402

BASE = "d8da26c"   # main after the house step (issue 16), where issue 17 starts
ROOT = Path(__file__).resolve().parent.parent
TIMEOUT_S = 300
COMPILE_MODES = {
    "default": [],
    "cubic": ["--interpolation", "cubic"],
    "sample30": ["--sample", "30"],
    "emit-score": ["--emit-score", "score.json"],
    "gltf": ["-o", "x.gltf"],
    "blinks": ["--blinks"],
}
PROFILES = ("azee", "facs", "arkit", "vrm")
PROFILE_FILE = ('name = "mine"\nextends = "arkit"\n[morph]\n'
                'AU12 = { approx = { mouthSmileLeft = 0.5, mouthSmileRight = 0.5 }, note = "softer" }\n'
                'AU21 = { approx = { mouthStretchLeft = 0.2, mouthStretchRight = 0.2 } }\n')
DELETIONS = 8
PLOT_EVERY = 3             # matplotlib makes a plot run ~4x a compile: every third input
SINGLE_MUTATIONS = ("examples/big-threatening.azee", "examples/big-threatening.vertical.azee",
                    "examples/multi-iraq-war.azee", "tests/published/orient-index.azee")
BOM = b"\xef\xbb\xbf"


@dataclass
class Case:
    family: str
    name: str
    argv: list[str]
    files: dict[str, bytes] = field(default_factory=dict)


@dataclass
class Side:
    label: str
    root: Path
    cache: Path


# -- the inputs ------------------------------------------------------------------------------

def azee_inputs(base: Path, head: Path) -> dict[str, bytes]:
    """Every .azee under examples/ and tests/: the base's text, and files only head has."""
    found: dict[str, bytes] = {}
    for root in (head, base):          # base last: its text wins where both have the file
        for top in ("examples", "tests"):
            for path in sorted((root / top).rglob("*.azee")):
                found[path.relative_to(root).as_posix()] = path.read_bytes()
    return dict(sorted(found.items()))


def companions(rel: str, inputs: dict[str, bytes]) -> tuple[dict[str, bytes], list[str]]:
    """X.azee applies X.rules.azee's definitions where that file exists (tests/published)."""
    rules = rel[:-len(".azee")] + ".rules.azee"
    if not rel.endswith(".rules.azee") and rules in inputs:
        return {rules: inputs[rules]}, ["--rules", rules]
    return {}, []


def code_positions(text: str) -> list[int]:
    """Offsets of the characters outside comment lines and line ends."""
    out, at = [], 0
    for line in text.splitlines(keepends=True):
        if not line.lstrip().startswith("#"):
            out += [at + i for i, ch in enumerate(line) if ch not in "\r\n"]
        at += len(line)
    return out


def value_end(text: str, start: int) -> int:
    """End of the functional-notation value starting at `start` (up to a top-level , or ))."""
    depth, i = 0, start
    while i < len(text):
        ch = text[i]
        if ch == "(":
            depth += 1
        elif ch == ")":
            if depth == 0:
                return i
            depth -= 1
        elif ch == "," and depth == 0:
            return i
        elif ch == "\n" and depth == 0:
            return i
        i += 1
    return i


def duplicate_named(text: str) -> str:
    """The first named argument given twice; without one, `sig` given twice to the first rule."""
    code, lines = code_only(text), text.splitlines(keepends=True)
    for i, line in enumerate(lines):            # vertical: 'name then its value at that indent
        if not line.lstrip().startswith("#") and re.match(r"\s*'[A-Za-z]", line) and i + 1 < len(lines):
            return "".join(lines[:i + 2] + lines[i:i + 2] + lines[i + 2:])
    m = re.search(r"(?<![\w'-])([a-z][\w-]*):\s", code)
    if m:
        end = value_end(text, m.end())
        return text[:end] + ", " + text[m.start():end] + text[end:]
    m = re.search(r"^( *):([a-z][\w-]*) *$", code, re.M)
    if m:                                      # vertical rule without named arguments
        pad = m.group(1) + " "
        return text[:m.end()] + f"\n{pad}'sig\n{pad}:hot\n{pad}'sig\n{pad}:hot" + text[m.end():]
    m = re.search(r"[a-z][\w-]*\(", code)
    if m:
        return text[:m.end()] + "sig: hot(), sig: hot(), " + text[m.end():]
    return text + "\nhot(sig: hot(), sig: hot())\n"


def code_only(text: str) -> str:
    """The text with comment lines blanked (same length, so offsets carry over)."""
    return "".join(re.sub(r"[^\r\n]", " ", line) if line.lstrip().startswith("#") else line
                   for line in text.splitlines(keepends=True))


def misspell_rule(text: str) -> str | None:
    code = code_only(text)
    m = re.search(r"(?<![\w'-])([a-z][\w-]{2,})\(", code) or re.search(r"^\s*:([a-z][\w-]{2,})", code, re.M)
    if not m:
        return None
    name = m.group(1)
    cut = len(name) // 2 + (1 if name[len(name) // 2] == "-" else 0)
    return text[:m.start(1)] + name[:cut] + name[cut + 1:] + text[m.end(1):]


def misspell_morph(text: str) -> str | None:
    code = code_only(text)
    m = (re.search(r"morph\(\s*'([\w+-]+)", code) or re.search(r"^\s*morph\s*\n\s*'([\w+-]+)", code, re.M)
         or re.search(r"'(AU\d+\w*)", code))
    if not m:
        return None
    return text[:m.end(1)] + text[m.end(1) - 1] + text[m.end(1):]


def unbalance(text: str, more: bool) -> str:
    code = code_only(text)
    if more:
        return text.rstrip("\n") + ")\n"
    at = code.rfind(")")
    if at >= 0:
        return text[:at] + text[at + 1:]
    lines = text.splitlines(keepends=True)
    for i, line in enumerate(lines):
        if line.strip() and not line.lstrip().startswith("#"):
            lines[i] = line.rstrip("\r\n") + "(" + line[len(line.rstrip("\r\n")):]
            break
    return "".join(lines)


def mutations(text: str) -> list[tuple[str, bytes]]:
    out: list[tuple[str, bytes]] = []
    code = code_positions(text)
    for k in range(1, DELETIONS + 1):
        if code:
            at = code[(k * len(code)) // (DELETIONS + 1)]
            out.append((f"delete@{at}", (text[:at] + text[at + 1:]).encode()))
    out.append(("duplicate-named", duplicate_named(text).encode()))
    for label, changed in (("misspell-rule", misspell_rule(text)), ("misspell-morph", misspell_morph(text))):
        if changed is not None:
            out.append((label, changed.encode()))
    out.append(("paren-missing", unbalance(text, more=False).encode()))
    out.append(("paren-extra", unbalance(text, more=True).encode()))
    out.append(("bom", BOM + text.encode()))
    return out


def known_bad(base: Path) -> list[Case]:
    """tests/test_diagnostics.py's CASES table (code -> source, files, options, command), read
    from the base's file without importing it (module-level plain assignments and helpers)."""
    path = base / "tests" / "test_diagnostics.py"
    if not path.exists():
        return []
    tree = ast.parse(path.read_text("utf-8"))
    scope: dict = {"struct": __import__("struct"), "re": re}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) or (isinstance(node, ast.Assign)
                                                 and all(isinstance(t, ast.Name) for t in node.targets)):
            try:
                exec(compile(ast.Module([node], []), str(path), "exec"), scope)
            except Exception:      # a line that needs pytest or azeec: not a plain input
                pass
    cases = []
    for code, entry in sorted(scope.get("CASES", {}).items()):
        source, files, options, command = entry[:4]
        inputs = {name: body if isinstance(body, bytes) else body.encode() for name, body in files.items()}
        if source is not None:
            inputs["u.azee"] = source if isinstance(source, bytes) else source.encode()
        options = [o.replace("{src}", "u.azee") for o in options]
        out = ["-o", "u.glb"] if command == "compile" and "-o" not in options else []
        cases.append(Case("known-bad", f"test_diagnostics {code}", [command, "u.azee", *out, *options], inputs))
    return cases


def built_avatars(base: Path, python: str, work: Path) -> dict[str, bytes]:
    """The avatars tests/avatars/builders.py makes (pygltflib, no azeec), built from the base."""
    script = ("import sys; from pathlib import Path; import builders as b; out = Path(sys.argv[1]);\n"
              "b.arkit_multimesh(out / 'rpm-like.glb'); b.vrm_avatar(out / 'v.vrm.glb');\n"
              "b.gltf_with_bin(out / 'sep')\n")
    out = work / "built-avatars"
    out.mkdir(parents=True)
    proc = subprocess.run([python, "-c", script, str(out)], cwd=base / "tests" / "avatars",
                          capture_output=True, text=True)
    if proc.returncode != 0:
        print(f"note: tests/avatars/builders.py did not build avatars: {proc.stderr.strip()[-300:]}")
        return {}
    return {f"avatars/{p.relative_to(out).as_posix()}": p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


def cases(base: Path, head: Path, python: str, work: Path, with_plot: bool) -> list[Case]:
    inputs = azee_inputs(base, head)
    out: list[Case] = []
    for i, (rel, body) in enumerate(inputs.items()):
        extra_files, extra = companions(rel, inputs)
        files = {rel: body, **extra_files}
        for mode, options in COMPILE_MODES.items():
            out.append(Case("compile", f"{rel} {mode}", ["compile", rel, *options, *extra], files))
        out.append(Case("compile", f"{rel} view --static", ["view", rel, "--static", "x.html", *extra], files))
        out.append(Case("commands", f"check {rel}", ["check", rel, *extra], files))
        for to in ("vertical", "functional"):
            out.append(Case("commands", f"fmt --to {to} {rel}", ["fmt", "--to", to, rel], files))
        if with_plot and i % PLOT_EVERY == 0:
            out.append(Case("plot", f"plot {rel}", ["plot", rel, "-o", "x.png", *extra], files))

    for argv in (["--help"], ["--version"], *([c, "--help"] for c in
                 ("compile", "plot", "check", "avatar-check", "view", "rules", "morphs", "fmt"))):
        out.append(Case("commands", " ".join(argv), argv))
    for argv in (["rules"], ["rules", "--check"], ["morphs"]):
        out.append(Case("library", " ".join(argv), argv))
    for rel in (r for r in inputs if r.endswith(".rules.azee")):
        out.append(Case("library", f"rules --check --rules {rel}", ["rules", "--check", "--rules", rel],
                        {rel: inputs[rel]}))

    avatars = {f"avatars/{p.name}": p.read_bytes() for p in sorted((base / "avatars").glob("*.glb"))}   # built-in
    avatars |= {f"avatars/{p.name}": p.read_bytes() for p in sorted((base / "tests" / "avatars").glob("*.gl*"))}
    avatars |= built_avatars(base, python, work)
    example = "examples/big-threatening.azee"
    extra_example = "examples/multi-info-about-surprise.azee"
    for rel in (r for r in avatars if r.endswith((".glb", ".gltf"))):
        files = dict(avatars, **{example: inputs[example], extra_example: inputs[extra_example],
                                 "mine.toml": PROFILE_FILE.encode()})
        out.append(Case("avatars", f"avatar-check {rel}", ["avatar-check", rel], files))
        out.append(Case("avatars", f"avatar-check --json {rel}", ["avatar-check", "--json", rel], files))
        out.append(Case("avatars", f"compile --avatar {rel}", ["compile", example, "--avatar", rel], files))
        out.append(Case("avatars", f"compile --avatar {rel} {extra_example}",
                        ["compile", extra_example, "--avatar", rel, "--emit-score", "s.json"], files))
        for profile in PROFILES:
            out.append(Case("avatars", f"compile --avatar {rel} --profile {profile}",
                            ["compile", example, "--avatar", rel, "--profile", profile, "-o", "p.glb"], files))
            out.append(Case("avatars", f"avatar-check {rel} --profile {profile}",
                            ["avatar-check", rel, "--profile", profile], files))
        out.append(Case("avatars", f"compile --avatar {rel} --profile-file",
                        ["compile", example, "--avatar", rel, "--profile-file", "mine.toml", "-o", "p.glb"], files))

    for rel, body in inputs.items():
        text = body.decode("utf-8", "replace")
        if rel.endswith(".rules.azee"):         # mutated definitions, applied by their X.azee
            applied = rel[:-len(".rules.azee")] + ".azee"
            if applied not in inputs:
                continue
            for label, changed in mutations(text):
                out.append(Case("mutations", f"{rel} {label}", ["check", applied, "--rules", rel],
                                {applied: inputs[applied], rel: changed}))
            continue
        extra_files, extra = companions(rel, inputs)
        mutated = {f"mutated/{Path(rel).stem}.{label}.azee": changed for label, changed in mutations(text)}
        if rel in SINGLE_MUTATIONS:             # one process per mutation: its own exit code
            for name, changed in mutated.items():
                out.append(Case("mutations", name, ["check", name, *extra], {name: changed, **extra_files}))
        # all of a file's mutations in one `check` (it reports every file): stderr and exit code compared
        out.append(Case("mutations", f"{rel}: {len(mutated)} mutations in one check",
                        ["check", *mutated, *extra], {**mutated, **extra_files}))
    out.append(Case("mutations", "empty file", ["check", "empty.azee"], {"empty.azee": b""}))
    out.append(Case("mutations", "lone BOM", ["check", "bom.azee"], {"bom.azee": BOM}))
    out.append(Case("mutations", "empty file compiled", ["compile", "empty.azee"], {"empty.azee": b""}))

    out += known_bad(base)
    for argv in ([], ["compile"], ["nosuch"], ["compile", "missing.azee"], ["compile", "--sample", "x", "u.azee"],
                 ["compile", "--interpolation", "spline", "u.azee"], ["fmt", "u.azee"]):
        out.append(Case("known-bad", "usage: azeec " + " ".join(argv), argv, {"u.azee": b"hot()\n"}))
    return out


# -- running and comparing -------------------------------------------------------------------

def env_for(side: Side) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("AZEEC_") and k != "PYTHONPATH"}
    env.update(PYTHONPATH=str(side.root), AZEEC_CACHE_DIR=str(side.cache), AZEEC_NO_CACHE="1")
    return env


def run_side(case: Case, side: Side, where: Path, python: str) -> tuple:
    if where.exists():
        shutil.rmtree(where)
    where.mkdir(parents=True)
    for rel, body in case.files.items():
        (where / rel).parent.mkdir(parents=True, exist_ok=True)
        (where / rel).write_bytes(body)
    try:
        proc = subprocess.run([python, "-m", "azeec", *case.argv], cwd=where, env=env_for(side),
                              capture_output=True, timeout=TIMEOUT_S, stdin=subprocess.DEVNULL)
        status, stdout, stderr = proc.returncode, proc.stdout, proc.stderr
    except subprocess.TimeoutExpired:
        status, stdout, stderr = f"timed out after {TIMEOUT_S} s", b"", b""
    files = {p.relative_to(where).as_posix(): p.read_bytes() for p in sorted(where.rglob("*")) if p.is_file()}
    return status, stdout, stderr, files


def first_difference(a: bytes, b: bytes) -> str:
    """Where two byte strings part: the line for text, the offset and bytes around it otherwise."""
    at = next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))
    try:
        ta, tb = a.decode("utf-8"), b.decode("utf-8")
    except UnicodeDecodeError:
        return (f"byte {at} of {len(a)} (base) / {len(b)} (head): base {a[at:at + 16].hex(' ')!r}, "
                f"head {b[at:at + 16].hex(' ')!r}")
    la, lb = ta.splitlines(), tb.splitlines()
    line = next((i for i, (x, y) in enumerate(zip(la, lb)) if x != y), min(len(la), len(lb)))
    col = next((i for i, (x, y) in enumerate(zip(la[line], lb[line])) if x != y), 0) \
        if line < min(len(la), len(lb)) else 0
    show = lambda ls: repr(ls[line][max(0, col - 60):col + 100]) if line < len(ls) else "(no such line)"
    return f"byte {at}, line {line + 1}, column {col + 1}: base {show(la)}\n      head {show(lb)}"


# A batch's summary line ends with the run's own clock ("0.14 s, 96.2 files/s"), which no two
# runs share, the base's with itself included: those two figures are compared as placeholders.
CLOCK = re.compile(rb"^(azeec: \d+ files: [^\n]*; )[\d.,]+ s, [\d.,]+ files/s$", re.M)


def _clock_masked(text: bytes) -> bytes:
    return CLOCK.sub(rb"\1<seconds>, <files/s>", text)


def compare(base: tuple, head: tuple) -> list[str]:
    diffs = []
    if base[0] != head[0]:
        diffs.append(f"exit code: base {base[0]}, head {head[0]}")
    for what, i in (("stdout", 1), ("stderr", 2)):
        if _clock_masked(base[i]) != _clock_masked(head[i]):
            diffs.append(f"{what}: {first_difference(base[i], head[i])}")
    for name in sorted(set(base[3]) | set(head[3])):
        if name not in head[3]:
            diffs.append(f"file {name}: only the base wrote it")
        elif name not in base[3]:
            diffs.append(f"file {name}: only head wrote it")
        elif base[3][name] != head[3][name]:
            diffs.append(f"file {name}: {first_difference(base[3][name], head[3][name])}")
    return diffs


# The changes issue 17 asks for, and nothing else: each maps a (base, head) pair of one text
# stream to what is left once that change is set aside, so that a case whose only differences
# are these is reported as permitted, not as the same (--strict counts them as differences).
SUMMARY = re.compile(rb"^azeec: \d+ files: .*\n", re.M)


def _without_batch_summary(base: bytes, head: bytes) -> tuple[bytes, bytes]:
    """`check` of several files ends with one summary line on the standard output."""
    return base, SUMMARY.sub(b"", head)


def _without_batch_options(base: bytes, head: bytes) -> tuple[bytes, bytes]:
    """compile and check gained -d, -j, --progress, --depfile and -MD, and take several
    inputs: their --help and usage texts are rewrapped around the new options, so such a
    text (the one that shows `[-j N]`, where the base's does not) is set aside whole. The
    usage line of every other command, and every other stream, still counts."""
    if b"[-j N]" in head and b"[-j N]" not in base and (b"usage: azeec compile" in head or b"usage: azeec check" in head):
        return b"", b""
    return base, head


def _without_plural_compile(base: bytes, head: bytes) -> tuple[bytes, bytes]:
    """`azeec --help` says compile takes files, in the plural."""
    return base, head.replace(b"compile .azee files to .glb animations", b"compile an .azee file to a .glb animation")


PERMITTED = (("batch summary line of check", _without_batch_summary),
             ("compile in the plural in azeec --help", _without_plural_compile),
             ("batch options in compile/check --help and usage", _without_batch_options))


def permitted(base: tuple, head: tuple) -> list[str]:
    """The permitted changes that account for every difference, or [] when they do not."""
    used = []
    b_out, b_err, h_out, h_err = base[1], base[2], head[1], head[2]
    for name, undo in PERMITTED:
        (nb_out, nh_out), (nb_err, nh_err) = undo(b_out, h_out), undo(b_err, h_err)
        if (nb_out, nh_out, nb_err, nh_err) != (b_out, h_out, b_err, h_err):
            used.append(name)
        b_out, h_out, b_err, h_err = nb_out, nh_out, nb_err, nh_err
    same = not compare((base[0], b_out, b_err, base[3]), (head[0], h_out, h_err, head[3]))
    return used if used and same else []


def run_case(index: int, case: Case, sides: tuple[Side, Side], work: Path, python: str) -> tuple[int, list[str], list[str], int]:
    """Both sides in the same folder, one after the other; returns the differences, the
    permitted changes that account for all of them, and the number of output files compared."""
    where = work / "cases" / f"{index:05d}"
    results = [run_side(case, side, where, python) for side in sides]
    shutil.rmtree(where, ignore_errors=True)
    diffs = compare(*results)
    return index, diffs, (permitted(*results) if diffs else []), len(results[0][3]) - len(case.files)


def has_matplotlib(python: str) -> bool:
    return subprocess.run([python, "-c", "import matplotlib"], capture_output=True).returncode == 0


def bytecode(root: Path, python: str) -> None:
    """Current bytecode for both sides, as `make bytecode`: faster runs, no other effect."""
    subprocess.run([python, "-m", "compileall", "-q", str(root / "azeec")], capture_output=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default=BASE, help=f"base commit (default {BASE}, where the house step starts)")
    ap.add_argument("--base-dir", type=Path, help="a checkout of the base to use instead of a temporary worktree")
    ap.add_argument("--keep", action="store_true", help="keep the temporary worktree and work folder")
    ap.add_argument("--jobs", type=int, default=2, help="cases run at once (default 2)")
    ap.add_argument("--python", default=sys.executable, help="interpreter for both sides (default: this one)")
    ap.add_argument("-k", dest="only", metavar="TEXT", help="only the cases whose family or name contains TEXT")
    ap.add_argument("--show", type=int, default=25, help="differing cases printed in full (default 25)")
    ap.add_argument("--strict", action="store_true", help="count the changes issue 17 permits as differences too")
    a = ap.parse_args()
    started = time.perf_counter()
    with base_checkout(ROOT, a.base, a.base_dir, "azeec-same-bytes-", a.keep) as (base, work):
        described = subprocess.run(["git", "-C", str(base), "log", "-1", "--format=%h %s"], capture_output=True,
                                   text=True).stdout.strip()
        print(f"base: {base} ({described or a.base})\nhead: {ROOT} (working tree, uncommitted changes included)")
        sides = (Side("base", base, work / "cache-base"), Side("head", ROOT, work / "cache-head"))
        for side in sides:
            bytecode(side.root, a.python)
        with_plot = has_matplotlib(a.python)
        todo = cases(base, ROOT, a.python, work, with_plot)
        if a.only:
            todo = [c for c in todo if a.only in c.family or a.only in c.name]
        families: dict[str, list[int]] = {}
        for case in todo:
            families.setdefault(case.family, [0, 0, 0])[0] += 1
        print(f"{len(todo)} cases, {a.jobs} at a time" + ("" if with_plot else
              f"; plot skipped: {a.python} has no matplotlib"), flush=True)
        differing: list[tuple[int, list[str]]] = []
        allowed: dict[str, int] = {}
        outputs = 0
        pool = concurrent.futures.ThreadPoolExecutor(a.jobs)
        futures = [pool.submit(run_case, i, c, sides, work, a.python) for i, c in enumerate(todo)]
        try:
            for done, future in enumerate(concurrent.futures.as_completed(futures), 1):
                index, diffs, permits, written = future.result()
                outputs += written
                if diffs and permits and not a.strict:
                    families[todo[index].family][2] += 1
                    for name in permits:
                        allowed[name] = allowed.get(name, 0) + 1
                elif diffs:
                    differing.append((index, diffs))
                    families[todo[index].family][1] += 1
                    if len(differing) <= a.show:
                        print(f"  differs: [{todo[index].family}] {todo[index].name}: {diffs[0][:160]}", flush=True)
                if done % 100 == 0:
                    print(f"  {done}/{len(todo)} cases, {len(differing)} differing, "
                          f"{time.perf_counter() - started:.0f} s", flush=True)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)     # stopped: the cases not begun are dropped
        for shown, (index, diffs) in enumerate(sorted(differing)):
            if shown >= a.show:
                print(f"... and {len(differing) - a.show} more differing cases")
                break
            case = todo[index]
            print(f"DIFFERS [{case.family}] {case.name}\n  $ azeec {' '.join(case.argv)}")
            for d in diffs[:4]:
                print(f"    {d}")
        print("family      cases  differing  permitted")
        for family, (count, bad, ok) in families.items():
            print(f"{family:10} {count:6}  {bad:9}  {ok:9}")
        print(f"{'total':10} {len(todo):6}  {len(differing):9}  {sum(f[2] for f in families.values()):9}"
              f"   ({outputs} output files compared)")
        for name, count in sorted(allowed.items()):
            print(f"permitted: {name}: {count} cases")
        cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
        print(f"wall time {time.perf_counter() - started:.0f} s (azeec runs: {cpu.ru_utime + cpu.ru_stime:.0f} s CPU; "
              f"load average {os.getloadavg()[0]:.1f})")
        return 1 if differing else 0


if __name__ == "__main__":
    raise SystemExit(main())
