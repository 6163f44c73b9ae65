"""azeec's command line. Heavy modules load inside the commands that use them.

Exit codes: 0 success (warnings allowed), 1 errors in the input, 2 usage
error, 3 the output could not be written, 70 internal error (a bug).

Output paths follow one rule in every command: `-o FILE` writes FILE; `-o DIR` (an existing
folder, or any path ending in /) writes DIR/<input stem> with the command's suffix; without
-o the input's name with that suffix. A folder that does not exist is E304, never created.
"""
from __future__ import annotations

import argparse
import gc
import os
import sys
from pathlib import Path

from azeec import __version__
from azeec.base.diagnostics import CompileError, Diagnostic, Sources, render, shown
from azeec.base.limits import MAX_SAMPLE_FPS

EXIT_OK, EXIT_INPUT, EXIT_USAGE, EXIT_OUTPUT, EXIT_INTERNAL = 0, 1, 2, 3, 70
EPILOG = ("Exit codes: 0 ok (warnings allowed), 1 errors in the input, 2 usage, 3 output not written,\n"
          "  70 internal error (a bug in azeec)\n"
          "`azeec COMMAND --help` lists a command's options; docs/diagnostics.md every diagnostic.")


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0 < value <= MAX_SAMPLE_FPS:
        raise argparse.ArgumentTypeError(f"expected a positive number, at most {MAX_SAMPLE_FPS:g}, got {text!r}")
    return value


def _text(text: str) -> str:
    """Text that can go into a UTF-8 file: bytes that are not UTF-8 arrive as surrogates."""
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise argparse.ArgumentTypeError(f"expected UTF-8 text, got {text!r}") from None
    return text


def _non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a number of seconds, 0 or more, got {text!r}")
    return value


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port from 0 to 65535, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="azeec", description="Compile AZee descriptions of sign-language utterances into glTF 2.0 "
        "facial animation.", epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"azeec {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    def source_options(p):
        p.add_argument("--notation", choices=("auto", "functional", "vertical"), default="auto",
                       help="AZee notation of the input (default: detected)")
        p.add_argument("--lexicon", action="append", type=Path, default=[], metavar="FILE",
                       help="extra lexicon of signs and durations (TOML); may repeat")
        p.add_argument("--rules", action="append", type=Path, default=[], metavar="FILE",
                       help="extra AZee rule definitions (.azee, like templates/); may repeat")
        p.add_argument("--rest", type=_non_negative, default=0.5, metavar="SECONDS",
                       help="neutral face before, between and after utterances (default 0.5)")
        p.add_argument("-q", "--quiet", action="store_true", help="print errors only: no warnings, no summary")

    def schedule_options(p):
        p.add_argument("--link-gap", type=_non_negative, default=0.4, metavar="SECONDS",
                       help="face blocks this close are linked apex to apex (default 0.4)")
        p.add_argument("--combine", type=Path, metavar="TOML",
                       help="combination policies instead of the built-in templates/combine.toml")
        p.add_argument("--blinks", action="store_true",
                       help="a natural blink between each two utterances (none during an eyes-closed rule)")

    def profile_options(p):
        p.add_argument("--profile", metavar="NAME", help="morph profile for the avatar's targets: azee, facs, "
                       "arkit, vrm (default: detected for each mesh)")
        p.add_argument("--profile-file", type=Path, metavar="TOML", help="your own morph profile (docs/avatars.md)")

    def command(name, **kw):
        return sub.add_parser(name, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter, **kw)

    p = command("compile", help="compile an .azee file to a .glb animation")
    p.add_argument("input", type=Path)
    p.add_argument("-o", "--output", metavar="OUT", help="output .glb, or .gltf for one JSON file with the buffer "
                   "embedded; a folder (existing, or ending in /) gets <input name>.glb (default: beside the input)")
    p.add_argument("--interpolation", choices=("linear", "cubic"), default="linear",
                   help="linear (default): LINEAR keys placed where the curves need them, within 5e-4 of the "
                   "scheduled weights, which every glTF importer plays as written; cubic: CUBICSPLINE keys, "
                   "exact for cubic eases and fewer, for players known to honour their tangents (Blender's "
                   "importer does not)")
    p.add_argument("--sample", type=_positive, metavar="FPS",
                   help="LINEAR keys at a fixed frame rate instead (not within 5e-4 between frames)")
    p.add_argument("--avatar", type=Path, metavar="GLB", help="drive this avatar (.glb or .gltf) instead of "
                   "the built-in bust")
    profile_options(p)
    p.add_argument("--name", type=_text, default="utterance", help="animation name in the file (default: utterance)")
    p.add_argument("--emit-score", metavar="JSON",
                   help="also write the timed blocks and every morph's keys, traced to their rules (a folder gets "
                   "<input name>.score.json)")
    schedule_options(p)
    source_options(p)

    p = command("plot", help="draw each active morph's weight over time, with the blocks under it (needs matplotlib)")
    p.add_argument("input", type=Path)
    p.add_argument("-o", "--output", metavar="OUT", help="output .png; a folder (existing, or ending in /) gets "
                   "<input name>.png (default: beside the input)")
    schedule_options(p)
    source_options(p)

    p = command("check", help="report diagnostics only")
    p.add_argument("inputs", type=Path, nargs="+")
    schedule_options(p)
    source_options(p)

    p = command("avatar-check", help="which AZee morphs an avatar shows exactly, approximately or not")
    p.add_argument("avatar", type=Path, help=".glb or .gltf")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    profile_options(p)

    p = command("view", help="play the animation in a local page, with its score under it; reloads on save",
                       description="Compile, then serve a page on 127.0.0.1 that plays the animation on the "
                       "avatar with its score's blocks and curves under it, and recompiles whenever the input or "
                       "a file it depends on is saved. Ctrl-C stops it.")
    p.add_argument("input", type=Path)
    p.add_argument("--port", type=_port, default=None, metavar="P",
                   help="port on 127.0.0.1 (default 8130; 0 picks a free one)")
    p.add_argument("--static", metavar="OUT.html",
                   help="write one self-contained page (animation and score inside) instead of serving; a folder "
                   "(existing, or ending in /) gets <input name>.html")
    p.add_argument("--open", action="store_true", help="open the page in the default browser")
    p.add_argument("--interpolation", choices=("linear", "cubic"), default="linear",
                   help="the keys, as compile: linear (default) or cubic (CUBICSPLINE)")
    p.add_argument("--sample", type=_positive, metavar="FPS", help="LINEAR keys resampled at FPS, as compile")
    p.add_argument("--avatar", type=Path, metavar="GLB", help="drive this avatar (.glb or .gltf) instead of "
                   "the built-in bust")
    profile_options(p)
    p.add_argument("--name", default="utterance", help="animation name in the file (default: utterance)")
    schedule_options(p)
    source_options(p)

    p = command("rules", help="list the rules, their parameters and what they do")
    p.add_argument("--check", action="store_true", help="check every rule (the built-in ones and --rules files), "
                   "used or not, and report what is wrong; exit 1 on errors")
    p.add_argument("--rules", action="append", type=Path, default=[], metavar="FILE",
                   help="extra AZee rule definitions (.azee); may repeat")
    p.add_argument("--lexicon", action="append", type=Path, default=[], metavar="FILE",
                   help="extra lexicon of signs and durations (TOML); may repeat")
    p.add_argument("-q", "--quiet", action="store_true", help="do not print warnings")
    command("morphs", help="list the morph set")

    p = command("fmt", help="print an .azee file in the vertical or functional notation")
    p.add_argument("input", type=Path)
    p.add_argument("--to", choices=("vertical", "functional"), required=True, help="the notation to print")
    p.add_argument("--notation", choices=("auto", "functional", "vertical"), default="auto",
                   help="AZee notation of the input (default: detected)")
    p.add_argument("-o", "--output", metavar="OUT", help="write here instead of the standard output; a folder "
                   "(existing, or ending in /) gets <input name>.azee")
    return parser


def run() -> None:
    """The `azeec` command: main(), then a quick exit. Every file azeec writes is
    complete and closed by then; tearing down the interpreter (numpy, lark, every
    object of the compile) would add a sixth to a one-sign run, for nothing. In this
    one-shot process the cyclic collector stays off: a compile makes no cycles
    (tests/test_compile.py), and collecting would only rescan what it keeps."""
    gc.disable()
    _standard_streams()
    _end_cleanly_on_signals()
    code = main()
    from azeec.base.output import cleanup
    cleanup()      # nothing is staged any more; and nothing may be after this
    try:
        sys.stdout.flush()
    except (BrokenPipeError, ValueError):   # the reader left, or the stream was closed
        pass
    except OSError as exc:                  # `azeec rules > /dev/full`
        code = _stdout_failed(exc) if code == EXIT_OK else code
    try:
        sys.stderr.flush()
    except (OSError, ValueError):   # nobody can read the diagnostics; the exit status still says
        pass
    os._exit(code)


def _end_cleanly_on_signals() -> None:
    """SIGINT, SIGTERM and SIGHUP first remove every temporary output file, wherever the
    worker thread is: no partial file is left. SIGTERM and SIGHUP then end azeec at once
    (unless a command handles them itself); SIGINT goes on as KeyboardInterrupt."""
    import signal

    from azeec.base.output import cleanup

    def end(signum, frame):
        cleanup()
        if signum == signal.SIGINT:   # then as Python would: commands that run on (view) stop on it
            raise KeyboardInterrupt
        try:
            print(f"azeec: stopped by {signal.Signals(signum).name}", file=sys.stderr, flush=True)
        except (OSError, ValueError):
            pass
        os._exit(128 + signum)
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):
        if hasattr(signal, name) and signal.getsignal(getattr(signal, name)) is not signal.SIG_IGN:
            signal.signal(getattr(signal, name), end)


def _standard_streams() -> None:
    """A closed stdin, stdout or stderr (`2>&-`) becomes /dev/null: no file azeec opens
    can take its number, and a warning cannot fail a compile that succeeded."""
    for fd, name, mode in ((0, "stdin", "r"), (1, "stdout", "w"), (2, "stderr", "w")):
        try:
            os.fstat(fd)
        except OSError:
            try:
                if os.open(os.devnull, os.O_RDWR) != fd:
                    continue
            except OSError:
                continue
        if getattr(sys, name) is None:
            setattr(sys, name, open(fd, mode, errors="backslashreplace", closefd=False))


def _stdout_failed(exc: OSError) -> int:
    try:
        print(f"azeec: error[E307]: cannot write the standard output: {exc.strerror or exc}", file=sys.stderr)
    except (OSError, ValueError):
        pass
    return EXIT_OUTPUT


def _one_thread_per_library() -> None:
    """numpy's BLAS would start a thread per core at import, each reserving its own
    stack: under a tight `ulimit -v` that start-up alone fails. azeec's arrays are
    small; one thread is enough, unless the user chose otherwise."""
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")


def main(argv: list[str] | None = None) -> int:
    _one_thread_per_library()
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        from azeec.base.limits import run_deep
        if args.command == "view":   # it serves until Ctrl-C, which only the main thread receives
            return cmd_view(args)
        return run_deep(COMMANDS[args.command], args)
    except RecursionError:   # a safety net: parse's nesting limit (E007) should come first
        print("azeec: error[E007]: the input nests too deeply for azeec", file=sys.stderr)
        return EXIT_INPUT
    except (MemoryError, ImportError) as exc:
        if isinstance(exc, ImportError) and not _out_of_memory(exc):
            return _internal(exc)
        print("azeec: error[E009]: azeec ran out of memory on this input\n"
              "  = hint: split it into several files; docs/diagnostics.md lists azeec's limits", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("azeec: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:   # `azeec rules | head`: the reader left, nothing is wrong
        sys.stderr.close()
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:    # writing the standard output failed (a full disk, /dev/full)
        return _stdout_failed(exc)
    except Exception as exc:  # a bug: say so plainly, never dump a traceback on a user
        return _internal(exc)


def _internal(exc: Exception) -> int:
    if os.environ.get("AZEEC_DEBUG"):
        raise exc
    print(f"azeec: internal error: {type(exc).__name__}: {shown(str(exc))}\n"
          "  = note: this is a bug in azeec; set AZEEC_DEBUG=1 for details", file=sys.stderr)
    return EXIT_INTERNAL


def _out_of_memory(exc: ImportError) -> bool:
    """numpy's libraries could not be mapped: the address space ran out (ulimit -v)."""
    text = f"{exc} {exc.__cause__ or ''} {exc.__context__ or ''}".lower()
    return "map" in text or "memory" in text


def _report(diagnostics: list[Diagnostic], sources: Sources, quiet: bool = False) -> None:
    try:
        for d in diagnostics:
            if quiet and not d.is_error:
                continue
            print(render(d, sources), file=sys.stderr)
    except (OSError, ValueError):   # nobody can read the diagnostics; the exit status still says
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stderr.fileno())
        except (OSError, ValueError):
            pass


def _options(args, **extra):
    from azeec.compiler import Options
    return Options(notation=args.notation, rest=args.rest, lexicons=tuple(args.lexicon), rules=tuple(args.rules),
                   **extra)


def _folder_missing(*targets: Path | None) -> bool:
    """E304 for an output whose folder is not there (see the module's docstring)."""
    from azeec.base.output import folder_problem
    for target in targets:
        problem = folder_problem(target) if target is not None else None
        if problem:
            print(f"azeec: error[E304]: cannot write {target}: {problem}", file=sys.stderr)
            return True
    return False


def cmd_compile(args) -> int:
    from azeec.compiler import compile_file
    from azeec.base.limits import forget_reads, inputs_read
    from azeec.base.output import output_path, refusal, write_all_atomic

    output = output_path(args.output, args.input, ".glb")
    score = output_path(args.emit_score, args.input, ".score.json") if args.emit_score else None
    sources = Sources()
    inputs = [args.input, *args.lexicon, *args.rules, *(p for p in (args.avatar, args.combine, args.profile_file) if p)]
    targets = [output, *([score] if score is not None else [])]
    forget_reads()
    if why := refusal(targets, inputs):
        print(f"azeec: error[E303]: {shown(why)}", file=sys.stderr)
        return EXIT_USAGE
    if _folder_missing(output, score):
        return EXIT_OUTPUT
    if args.sample and args.interpolation == "cubic":
        print("azeec: error: --sample writes LINEAR keys; it cannot be combined with --interpolation cubic",
              file=sys.stderr)
        return EXIT_USAGE
    options = _options(args, interpolation=args.interpolation, sample_fps=args.sample, avatar=args.avatar,
                       animation_name=args.name, link_gap=args.link_gap, combine=args.combine, blinks=args.blinks,
                       profile=args.profile,
                       profile_file=args.profile_file)
    try:
        result = compile_file(args.input, options, sources)
    except CompileError as exc:
        _report(exc.diagnostics, sources)
        return EXIT_INPUT
    _report(result.diagnostics, sources, args.quiet)
    if why := refusal(targets, inputs, inputs_read()):   # every file the compile read (a .gltf's buffers)
        print(f"azeec: error[E303]: {shown(why)}", file=sys.stderr)
        return EXIT_USAGE
    data = result.glb
    if output.suffix.lower() == ".gltf":
        from azeec.gltf.export import embedded_gltf
        data = embedded_gltf(result.glb)
    outputs = [(output, data)]
    if score is not None:
        from azeec.pipeline.trace import score_json
        outputs.append((score, score_json(result).encode("utf-8", "replace")))   # names may not be UTF-8
    try:
        write_all_atomic(outputs)
    except OSError as exc:
        print(f"azeec: error[E304]: cannot write {shown(str(exc.filename or output))}: {exc.strerror or exc}",
              file=sys.stderr)
        return EXIT_OUTPUT
    if not args.quiet:
        keys = result.keyframes
        also = f"; the score in {score}" if score is not None else ""
        _say(f"azeec: wrote {output}: {result.score.duration:.2f} s, {keys.count:,} {keys.interpolation} keys "
             f"for {len(keys.morphs)} morphs, {len(data):,} bytes{also}")
    return EXIT_OK


def _say(line: str) -> None:
    try:
        print(line)
    except BrokenPipeError:     # nobody reads the summary; the file is written all the same
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def cmd_plot(args) -> int:
    from azeec.compiler import compile_file
    from azeec.base.output import output_path, refusal, write_atomic

    try:
        import matplotlib  # noqa: F401  (only to know it is there before compiling)
    except ImportError as exc:
        print(f"azeec: error[E305]: plotting needs matplotlib ({exc})\n"
              "  = hint: pip install 'azeec[plot]'", file=sys.stderr)
        return EXIT_OUTPUT
    output = output_path(args.output, args.input, ".png")
    if why := refusal([output], [args.input, *args.lexicon, *args.rules, *([args.combine] if args.combine else [])]):
        print(f"azeec: error[E303]: {shown(why)}", file=sys.stderr)
        return EXIT_USAGE
    if _folder_missing(output):
        return EXIT_OUTPUT
    sources = Sources()
    try:
        result = compile_file(args.input, _options(args, link_gap=args.link_gap, combine=args.combine, blinks=args.blinks), sources,
                              export=False)
    except CompileError as exc:
        _report(exc.diagnostics, sources)
        return EXIT_INPUT
    _report(result.diagnostics, sources, args.quiet)
    from azeec.cli.plot import plot_png
    data = plot_png(result, title=args.input.name)
    try:
        write_atomic(output, data)
    except OSError as exc:
        print(f"azeec: error[E304]: cannot write {shown(str(output))}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_OUTPUT
    if not args.quiet:
        _say(f"azeec: wrote {output}: {len(result.timeline.curves)} morphs over {result.score.duration:.2f} s, "
             f"{len(data):,} bytes")
    return EXIT_OK


def cmd_check(args) -> int:
    from azeec.compiler import compile_file

    status = EXIT_OK
    for path in args.inputs:
        sources = Sources()
        try:
            result = compile_file(path, _options(args, link_gap=args.link_gap, combine=args.combine, blinks=args.blinks), sources,
                                  export=False)
        except CompileError as exc:
            _report(exc.diagnostics, sources)
            status = EXIT_INPUT
            continue
        _report(result.diagnostics, sources, args.quiet)
    return status


def cmd_rules(args) -> int:
    from azeec.data.library import load_library

    sources = Sources()
    try:
        lib = load_library(list(args.lexicon), list(args.rules))
    except CompileError as exc:
        _quote_user_files(sources, [*args.lexicon, *args.rules])
        _report(exc.diagnostics, sources)
        return EXIT_INPUT
    if args.check:
        _quote_user_files(sources, [*args.lexicon, *args.rules])
        _report(lib.diagnostics, sources, args.quiet)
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
    from azeec.language.fmt import format_text
    from azeec.base.limits import read_text
    from azeec.base.output import output_path, same_file, write_atomic

    sources = Sources()
    output = output_path(args.output, args.input, ".azee") if args.output is not None else None
    if output is not None and same_file(args.input, output):
        print(f"azeec: error[E303]: refusing to write over an input file: {output}", file=sys.stderr)
        return EXIT_USAGE
    if _folder_missing(output):
        return EXIT_OUTPUT
    try:
        text = read_text(args.input)
        sources.add(str(args.input), text)
        printed = format_text(text, str(args.input), args.to, args.notation)
    except CompileError as exc:
        _report(exc.diagnostics, sources)
        return EXIT_INPUT
    if output is None:
        sys.stdout.write(printed)
        return EXIT_OK
    try:
        write_atomic(output, printed.encode("utf-8"))
    except OSError as exc:
        print(f"azeec: error[E304]: cannot write {shown(str(output))}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_OUTPUT
    return EXIT_OK


def cmd_morphs(args) -> int:
    from azeec.data.morphset import load_morphset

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
    from azeec.view.command import run
    from azeec.view.server import DEFAULT_PORT

    from azeec.base.output import output_path

    gc.enable()    # a long-running server: run() turned the collector off for one-shot commands
    if args.sample and args.interpolation == "cubic":
        print("azeec: error: --sample writes LINEAR keys; it cannot be combined with --interpolation cubic",
              file=sys.stderr)
        return EXIT_USAGE
    static = output_path(args.static, args.input, ".html") if args.static is not None else None
    if _folder_missing(static):
        return EXIT_OUTPUT
    options = _options(args, interpolation=args.interpolation, sample_fps=args.sample, avatar=args.avatar,
                       animation_name=args.name, link_gap=args.link_gap, combine=args.combine, profile=args.profile,
                       profile_file=args.profile_file)
    inputs = [args.input, *args.lexicon, *args.rules, *(p for p in (args.avatar, args.combine, args.profile_file) if p)]
    port = DEFAULT_PORT if args.port is None else args.port
    return run(args.input, options, port, static, args.quiet, args.open, inputs)


def cmd_avatar_check(args) -> int:
    from azeec.gltf.avatar_check import run
    return run(args)


COMMANDS = {"avatar-check": cmd_avatar_check, "compile": cmd_compile, "check": cmd_check, "rules": cmd_rules,
            "morphs": cmd_morphs, "plot": cmd_plot, "fmt": cmd_fmt, "view": cmd_view}
