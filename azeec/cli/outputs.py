"""Where `azeec compile` writes, decided before anything is compiled.

One input: `-o FILE` writes FILE; `-o DIR` (an existing folder, or any path ending in /) or
`-d DIR` writes DIR/<input stem>.glb; without either, the input's name with .glb beside it.
Several inputs: each follows the same rule, so `-o` (and `--emit-score`) must name a folder
(E309), and no two inputs may write one file (E308, naming both); no output may replace an
input of the batch (E303). `-MD` adds OUT.d beside each output (out/x.glb: out/x.d), as gcc does.
"""
from __future__ import annotations

import os
from pathlib import Path

from azeec.base.diagnostics import codes as diag
from azeec.base.diagnostics.render import shown
from azeec.base.output import names_folder, output_path, refusal
from azeec.base.records import record
from azeec.cli.report import EXIT_USAGE, fail


@record(eq=False, repr=False)
class Plan:
    """One input's outputs."""
    input: Path
    output: Path
    score: Path | None = None
    depfile: Path | None = None     # -MD, or --depfile with one input

    @property
    def targets(self) -> list[Path]:
        return [self.output, *([self.score] if self.score is not None else []),
                *([self.depfile] if self.depfile is not None else [])]

    @property
    def made(self) -> list[Path]:
        """What the depfile names as made by the compile: the .glb and the score."""
        return [self.output, *([self.score] if self.score is not None else [])]


def common_inputs(args) -> list[Path]:
    """The files every input's compile reads besides itself (and the @LIST files that named the
    inputs: no output may replace one either)."""
    return [*args.lexicon, *args.rules, *(p for p in (args.avatar, args.combine, args.profile_file) if p),
            *getattr(args, "lists", ())]


def plans(args) -> list[Plan] | int:
    """Each input's outputs, or the usage error (exit 2) that stops the run before it starts."""
    several = len(args.input) > 1
    given = f"{args.output_dir}{os.sep}" if args.output_dir is not None else args.output
    for option, value in (("-o", args.output), ("--emit-score", args.emit_score)):
        if several and value is not None and not names_folder(value):
            return fail(diag.one_file_for_many(option=option, output=shown(value), count=len(args.input)),
                        EXIT_USAGE)
    found = []
    for path in args.input:
        output = output_path(given, path, ".glb")
        score = output_path(args.emit_score, path, ".score.json") if args.emit_score else None
        depfile = output.with_suffix(".d") if args.md else Path(args.depfile) if args.depfile and not several \
            else None
        found.append(Plan(path, output, score, depfile))
    if several and (status := _collisions(found, Path(args.depfile) if args.depfile else None)):
        return status
    return found


def _key(path: Path) -> str:
    return os.path.realpath(path)


def _collisions(found: list[Plan], depfile: Path | None) -> int | None:
    """E308 for two inputs that would write one file (or one input given twice), E303 for an
    output that is an input of the batch; every one reported, before anything runs."""
    inputs: dict[str, Path] = {}
    position: dict[str, int] = {}
    problems = []
    for number, plan in enumerate(found, 1):
        key = _key(plan.input)
        if key not in inputs:
            inputs[key], position[key] = plan.input, number
        elif str(inputs[key]) == str(plan.input):
            problems.append(diag.input_twice(input=shown(str(plan.input)), first=position[key], second=number))
        else:
            problems.append(diag.same_input(input=shown(str(plan.input)), earlier=shown(str(inputs[key])),
                                            first=position[key], second=number))
    if problems:
        return _all(problems)
    written: dict[str, Path] = {_key(depfile): None} if depfile is not None else {}
    for plan in found:
        for target in plan.targets:
            key = _key(target)
            if key in inputs:
                problems.append(diag.refused(why=shown(f"refusing to write over an input file: {target}")))
            elif key in written and written[key] is not plan.input:   # within one input: refused() says it
                first = written[key]
                problems.append(diag.outputs_collide(input=shown(str(plan.input)), output=shown(str(target)),
                                                     first=shown(str(first) if first else "--depfile")))
            elif key not in written:
                written[key] = plan.input
    return _all(problems) if problems else None


def _all(problems) -> int:
    for problem in problems:
        fail(problem, EXIT_USAGE)
    return EXIT_USAGE


def refused(found: list[Plan], common: list[Path], depfile: Path | None) -> int | None:
    """E303 as one input has it (an output that is an input, two outputs in one file, azeec's own files)."""
    for plan in found:
        if why := refusal(plan.targets, [plan.input, *common]):
            return fail(diag.refused(why=shown(why)), EXIT_USAGE)
    if depfile is not None and len(found) > 1 and (why := refusal([depfile], common)):
        return fail(diag.refused(why=shown(why)), EXIT_USAGE)
    return None
