"""The commands: each reads its inputs, reports its diagnostics (report.py) and writes
its outputs whole or not at all, returning the exit status.

Output paths follow one rule in every command: `-o FILE` writes FILE; `-o DIR` (an existing
folder, or any path ending in /) writes DIR/<input stem> with the command's suffix; without
-o the input's name with that suffix. A folder that does not exist is E304, never created.
`compile` and `check` take several inputs (cli/outputs.py names their outputs, cli/batch.py
runs them).
"""
from __future__ import annotations

import gc
import sys
from functools import partial
from pathlib import Path

from azeec.base.diagnostics import CompileError, Sources
from azeec.base.diagnostics import codes as diag
from azeec.base.diagnostics.render import shown
from azeec.base.limits import files_read, forget_reads, inputs_read, read_text
from azeec.base.output import folder_problem, output_path, refusal, same_file, write_all_atomic, write_atomic
from azeec.cli import batch, depfile, report
from azeec.cli.outputs import Plan, common_inputs, plans, refused
from azeec.cli.report import EXIT_INPUT, EXIT_OK, EXIT_OUTPUT, EXIT_USAGE, fail, say
from azeec.compiler import Options, Shared, compile_file
from azeec.data.library import load_library
from azeec.data.morphset import load_morphset


def _options(args, **extra):
    return Options(notation=args.notation, rest=args.rest, lexicons=tuple(args.lexicon), rules=tuple(args.rules),
                   **extra)


def _scheduled(args):
    """The options of a command that schedules but writes no .glb (plot, check)."""
    return _options(args, link_gap=args.link_gap, combine=args.combine, blinks=args.blinks)


def _folder_missing(*targets: Path | None) -> bool:
    """E304 for an output whose folder is not there (see the module's docstring)."""
    for target in targets:
        problem = folder_problem(target) if target is not None else None
        if problem:
            fail(diag.cannot_write(path=target, why=problem), EXIT_OUTPUT)
            return True
    return False


def cmd_compile(args) -> int:
    found = plans(args)
    if isinstance(found, int):
        return found
    common = common_inputs(args)
    rules_file = Path(args.depfile) if args.depfile else None    # --depfile: of the whole batch, or of one input
    forget_reads()
    if status := refused(found, common, rules_file):
        return status
    if _folder_missing(*(t for plan in found for t in plan.targets), *([rules_file] if len(found) > 1 else [])):
        return EXIT_OUTPUT
    if args.sample and args.interpolation == "cubic":
        return fail(diag.sample_with_cubic(), EXIT_USAGE)
    options = _options(args, interpolation=args.interpolation, sample_fps=args.sample, avatar=args.avatar,
                       animation_name=args.name, link_gap=args.link_gap, combine=args.combine, blinks=args.blinks,
                       profile=args.profile,
                       profile_file=args.profile_file)
    work = partial(_compile_one, args, options, Shared(), found, common, len(found) == 1)
    if len(found) == 1:
        return work(0, found[0].input)[0]
    start = batch.clock()
    results = batch.run(work, [plan.input for plan in found], args.jobs, batch.shows_progress(args.progress,
                                                                                               len(found)))
    status = report.worst(r.status for r in results)
    if rules_file is not None and status == EXIT_OK:
        status = _write_depfile(rules_file, [(found[r.index].made, list(r.read)) for r in results])
    if not args.quiet:
        say(batch.summary("compiled", results, batch.clock() - start))
    return status


def _compile_one(args, options: Options, shared: Shared, found: list[Plan], common: list[Path], single: bool,
                 index: int, path: Path) -> tuple[int, list[str]]:
    """One input compiled and its outputs written: (exit status, the files its compile read)."""
    plan = found[index]
    output, score = plan.output, plan.score
    sources = Sources()
    try:
        result = compile_file(path, options, sources, shared=shared, lean=score is None)   # --emit-score traces it all
    except CompileError as exc:
        report.report(exc.diagnostics, sources)
        return EXIT_INPUT, []
    report.report(result.diagnostics, sources, args.quiet)
    if why := refusal(plan.targets, [path, *common], inputs_read()):   # every file the compile read (a .gltf's buffers)
        return fail(diag.refused(why=shown(why)), EXIT_USAGE), []
    data = result.glb
    if output.suffix.lower() == ".gltf":
        from azeec.gltf.export import embedded_gltf   # lazy: only a .gltf output needs it
        data = embedded_gltf(bytes(result.glb))
    outputs = [(output, data)]
    if score is not None:
        from azeec.pipeline.trace import score_json   # lazy: only --emit-score needs it
        outputs.append((score, score_json(result).encode("utf-8", "replace")))   # names may not be UTF-8
    read = files_read()
    if plan.depfile is not None:
        if status := _unwritable(plan.depfile, [*map(str, plan.made), *read]):
            return status, []
        text = depfile.rules([([str(t) for t in plan.made], read)])
        outputs.append((plan.depfile, text.encode("utf-8", "surrogateescape")))   # names as the file system has them
    try:
        write_all_atomic(outputs)
    except OSError as exc:
        return _write_failed(exc, output), []
    if single and not args.quiet:
        keys = result.keyframes
        also = f"; the score in {score}" if score is not None else ""
        say(f"azeec: wrote {output}: {result.duration:.2f} s, {keys.count:,} {keys.interpolation} keys "
             f"for {len(keys.morphs)} morphs, {len(data):,} bytes{also}")
    return EXIT_OK, read


def _unwritable(target: Path, names: list[str]) -> int | None:
    if bad := depfile.unwritable(names):
        return fail(diag.cannot_write(path=shown(str(target)), why=f"Make cannot name the file {shown(bad)}"),
                    EXIT_OUTPUT)
    return None


def _write_depfile(target: Path, entries: list[tuple[list[Path], list[str]]]) -> int:
    """--depfile FILE of a batch: one rule per input, written once every input compiled."""
    entries = [([str(t) for t in made], read) for made, read in entries]
    if status := _unwritable(target, [name for made, read in entries for name in (*made, *read)]):
        return status
    try:
        write_atomic(target, depfile.rules(entries).encode("utf-8", "surrogateescape"))
    except OSError as exc:
        return _write_failed(exc, target)
    return EXIT_OK


def _write_failed(exc: OSError, target: Path) -> int:
    """E304 for a write that failed, naming the file the system names (one of several outputs)."""
    return fail(diag.cannot_write(path=shown(str(exc.filename or target)), why=exc.strerror or exc), EXIT_OUTPUT)


def cmd_plot(args) -> int:
    try:
        import matplotlib  # noqa: F401  (lazy: only to know it is there before compiling; it is optional)
    except ImportError as exc:
        return fail(diag.no_matplotlib(why=exc), EXIT_OUTPUT)
    output = output_path(args.output, args.input, ".png")
    if why := refusal([output], [args.input, *args.lexicon, *args.rules, *([args.combine] if args.combine else [])]):
        return fail(diag.refused(why=shown(why)), EXIT_USAGE)
    if _folder_missing(output):
        return EXIT_OUTPUT
    sources = Sources()
    try:
        result = compile_file(args.input, _scheduled(args), sources, export=False, keys=False)
    except CompileError as exc:
        report.report(exc.diagnostics, sources)
        return EXIT_INPUT
    report.report(result.diagnostics, sources, args.quiet)
    from azeec.cli.plot import plot_png   # lazy: matplotlib, optional
    data = plot_png(result, title=args.input.name)
    try:
        write_atomic(output, data)
    except OSError as exc:
        return fail(diag.cannot_write(path=shown(str(output)), why=exc.strerror or exc), EXIT_OUTPUT)
    if not args.quiet:
        say(f"azeec: wrote {output}: {len(result.timeline.curves)} morphs over {result.score.duration:.2f} s, "
             f"{len(data):,} bytes")
    return EXIT_OK


def cmd_check(args) -> int:
    work = partial(_check_one, args, _scheduled(args), Shared())
    if len(args.inputs) == 1:
        return work(0, args.inputs[0])[0]
    start = batch.clock()
    results = batch.run(work, args.inputs, args.jobs, batch.shows_progress(args.progress, len(args.inputs)))
    if not args.quiet:
        say(batch.summary("checked", results, batch.clock() - start))
    return report.worst(r.status for r in results)


def _check_one(args, options: Options, shared: Shared, index: int, path: Path) -> tuple[int, list[str]]:
    sources = Sources()
    try:
        result = compile_file(path, options, sources, export=False, shared=shared, keys=False, correctives=False)
    except CompileError as exc:
        report.report(exc.diagnostics, sources)
        return EXIT_INPUT, []
    report.report(result.diagnostics, sources, args.quiet)
    return EXIT_OK, []


def cmd_rules(args) -> int:
    sources = Sources()
    try:
        lib = load_library(list(args.lexicon), list(args.rules))
    except CompileError as exc:
        _quote_user_files(sources, [*args.lexicon, *args.rules])
        report.report(exc.diagnostics, sources)
        return EXIT_INPUT
    if args.check:
        _quote_user_files(sources, [*args.lexicon, *args.rules])
        report.report(lib.diagnostics, sources, args.quiet)
        if not report.as_json_lines():   # the standard error holds only JSON lines then
            print(f"{len(lib.rules)} rules checked, {len(lib.signs)} signs", file=sys.stderr)
        return EXIT_OK
    for rule in sorted(lib.rules.values(), key=lambda r: r.name):
        doc = f"alias of {rule.alias_of}: {rule.doc}" if rule.alias_of else rule.doc
        print(f"{rule.signature():32} {doc}")
    print(f"\n{len(lib.signs)} lexical signs in the lexicon: " + ", ".join(sorted(lib.signs)))
    return EXIT_OK


def _quote_user_files(sources: Sources, paths) -> None:
    """The user's lexicon and rules files, so diagnostics can quote their lines."""
    for path in paths:
        try:
            sources.add(str(path), Path(path).read_text("utf-8", errors="replace"))
        except OSError:
            pass


def cmd_fmt(args) -> int:
    from azeec.language.fmt import format_text   # lazy: compile has no use for it (4% of its import time, -X importtime)

    sources = Sources()
    output = output_path(args.output, args.input, ".azee") if args.output is not None else None
    if output is not None and same_file(args.input, output):
        return fail(diag.overwrite_input(output=output), EXIT_USAGE)
    if _folder_missing(output):
        return EXIT_OUTPUT
    try:
        text = read_text(args.input)
        sources.add(str(args.input), text)
        printed = format_text(text, str(args.input), args.to, args.notation)
    except CompileError as exc:
        report.report(exc.diagnostics, sources)
        return EXIT_INPUT
    if output is None:
        sys.stdout.write(printed)
        return EXIT_OK
    try:
        write_atomic(output, printed.encode("utf-8"))
    except OSError as exc:
        return fail(diag.cannot_write(path=shown(str(output)), why=exc.strerror or exc), EXIT_OUTPUT)
    return EXIT_OK


def cmd_morphs(args) -> int:
    ms = load_morphset()
    print(f"{ms.title} ({len(ms.morphs)} morphs)")
    for m in ms.morphs:
        extra = f" (alternative of {m.alt_of})" if m.alt_of else ""
        print(f"{m.id:18} {m.region:7} {m.side:5} {m.name}{extra}")
    if ms.aliases:
        print("\naliases: " + ", ".join(f"{a} -> {t}" for a, t in sorted(ms.aliases.items())))
    regions: dict[str, list[str]] = {}
    for morph, region in ms.carried.items():
        regions.setdefault(region, []).append(morph)
    for region, morphs in regions.items():
        print(f"\ncarried, not animated ({region}): " + ", ".join(morphs))
    return EXIT_OK


def cmd_view(args) -> int:
    from azeec.view.command import run   # lazy: the preview server (http.server, threads) only for `azeec view`
    from azeec.view.server import DEFAULT_PORT

    gc.enable()    # a long-running server: run() turned the collector off for one-shot commands
    if args.sample and args.interpolation == "cubic":
        return fail(diag.sample_with_cubic(), EXIT_USAGE)
    static = output_path(args.static, args.input, ".html") if args.static is not None else None
    if _folder_missing(static):
        return EXIT_OUTPUT
    options = _options(args, interpolation=args.interpolation, sample_fps=args.sample, avatar=args.avatar,
                       animation_name=args.name, link_gap=args.link_gap, combine=args.combine, profile=args.profile,
                       profile_file=args.profile_file)
    inputs = [args.input, *args.lexicon, *args.rules, *(p for p in (args.avatar, args.combine, args.profile_file) if p)]
    port = DEFAULT_PORT if args.port is None else args.port
    return run(args.input, options, port, static, args.quiet, args.open, inputs, args.diagnostics)


def cmd_avatar_check(args) -> int:
    from azeec.gltf.avatar_check import run   # lazy: only for `azeec avatar-check`
    return run(args)


COMMANDS = {"avatar-check": cmd_avatar_check, "compile": cmd_compile, "check": cmd_check, "rules": cmd_rules,
            "morphs": cmd_morphs, "plot": cmd_plot, "fmt": cmd_fmt, "view": cmd_view}
