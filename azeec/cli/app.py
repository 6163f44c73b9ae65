"""azeec's command line: the process around a command. It reads the arguments
(parser.py), runs the command (commands.py) on a deep stack, and turns what no command
catches (a stack or memory exhausted, a closed pipe, a bug) into a diagnostic and an
exit status.

Exit codes: 0 success (warnings allowed), 1 errors in the input, 2 usage
error, 3 the output could not be written, 70 internal error (a bug).
"""
from __future__ import annotations

import gc
import os
import signal
import sys

from azeec.base.diagnostics import codes as diag
from azeec.base.limits import run_deep
from azeec.base.output import cleanup
from azeec.base.records import keep_compiled
from azeec.cli import report
from azeec.cli import batch
from azeec.cli.report import EXIT_OK, EXIT_OUTPUT, EXIT_USAGE
from azeec.cli.parser import build_parser, json_requested, parse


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
    cleanup()      # nothing is staged any more; and nothing may be after this
    keep_compiled()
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
    def end(signum, frame):
        cleanup()
        batch.stop_workers()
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
        report.fail(diag.stdout_failed(why=exc.strerror or exc), EXIT_OUTPUT)
    except (OSError, ValueError):
        pass
    return EXIT_OUTPUT


def main(argv: list[str] | None = None) -> int:
    given = sys.argv[1:] if argv is None else argv
    parser = build_parser(given)
    report.use("json" if json_requested(given) else "text")
    args = parse(parser, argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    report.use(getattr(args, "diagnostics", "text"))
    # lazy: the commands bring in the pipeline (numpy, lark, every stage), which `--version`,
    # `--help` and a usage error do without: `azeec --version` 167 -> 52 ms (paired runs)
    from azeec.cli.commands import COMMANDS, cmd_view
    try:
        if args.command == "view":   # it serves until Ctrl-C, which only the main thread receives
            return cmd_view(args)
        return run_deep(COMMANDS[args.command], args)
    except KeyboardInterrupt:
        print("azeec: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:   # `azeec rules | head`: the reader left, nothing is wrong
        sys.stderr.close()
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except (RecursionError, MemoryError, ImportError) as exc:
        return report.unexpected(exc)
    except OSError as exc:    # writing the standard output failed (a full disk, /dev/full)
        return _stdout_failed(exc)
    except Exception as exc:  # a bug: say so plainly, never dump a traceback on a user
        return report.unexpected(exc)
