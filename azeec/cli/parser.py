"""azeec's command line, as argparse reads it: the commands, their options, and the
checks of option values (a usage error, exit 2, before anything is read)."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from azeec import __version__
from azeec.base.diagnostics import CompileError
from azeec.base.diagnostics import codes as diag
from azeec.base.diagnostics.render import FORMATS, as_json
from azeec.base.limits import MAX_FILE_BYTES, MAX_SAMPLE_FPS, read_input
from azeec.cli import report

EPILOG = ("Exit codes: 0 ok (warnings allowed), 1 errors in the input, 2 usage, 3 output not written,\n"
          "  70 internal error (a bug in azeec)\n"
          "`azeec COMMAND --help` lists a command's options; docs/diagnostics.md every diagnostic.")
BATCH_EPILOG = EPILOG.replace("(a bug in azeec)\n", "(a bug in azeec); of several inputs, the worst: 70, 3, 2, 1, 0\n")


class Formatter(argparse.RawDescriptionHelpFormatter):
    """argparse's formatter, as wide as shutil.get_terminal_size says, without importing shutil:
    argparse makes a formatter for every option it is given, and shutil (with the compression
    modules it imports) was 2.1 ms of a one-sign compile."""

    def __init__(self, prog, indent_increment=2, max_help_position=24, width=None):
        super().__init__(prog, indent_increment, max_help_position, _columns() - 2 if width is None else width)


def _columns() -> int:
    """shutil.get_terminal_size().columns: a positive COLUMNS, else the terminal's, else 80."""
    try:
        columns = int(os.environ["COLUMNS"])
    except (KeyError, ValueError):
        columns = 0
    if columns <= 0:
        try:
            columns = os.get_terminal_size(sys.__stdout__.fileno()).columns or 80
        except (AttributeError, ValueError, OSError):
            columns = 80
    return columns


class Parser(argparse.ArgumentParser):
    """argparse, whose usage errors are a JSON line too under `--diagnostics json`."""

    def error(self, message: str):
        if report.as_json_lines():
            print(as_json(diag.usage(message=message)), file=sys.stderr)
            self.exit(2)
        super().error(message)


def parse(parser: argparse.ArgumentParser, argv: list[str] | None) -> argparse.Namespace:
    """parse_args, except that the inputs of `compile` and `check` may come after options too
    (`azeec compile a.azee -d out b.azee`): argparse takes one run of them only; and that an
    input `@LIST` stands for the files LIST names (`with_lists`)."""
    args, extra = parser.parse_known_args(argv)
    inputs = getattr(args, "input", None) if args.command == "compile" else getattr(args, "inputs", None)
    if extra and isinstance(inputs, list) and not any(a.startswith("-") for a in extra):
        inputs.extend(Path(a) for a in extra)
    elif extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    args.lists = []
    if isinstance(inputs, list):
        inputs[:], args.lists = with_lists(inputs)
        if not inputs:
            parser.error(f"no input files: {', '.join(f'@{p}' for p in args.lists)} names none")
    return args


def with_lists(inputs: list[Path]) -> tuple[list[Path], list[Path]]:
    """`azeec compile @LIST` (and `check`): each input `@LIST` is replaced by the files LIST
    names, one per line (blank lines skipped) or, if it holds a NUL byte, one per NUL-separated
    field (as `find -print0` writes), so a corpus of any size or any file names needs no shell
    expansion. Lists do not nest; `./@x.azee` is a file whose name starts with @. A list that
    cannot be read is a usage error (exit 2) before anything runs. Returns the inputs and the lists."""
    out, lists = [], []
    for given in inputs:
        name = str(given)
        if not name.startswith("@") or name == "@":
            out.append(given)
            continue
        try:
            data = read_input(name[1:], MAX_FILE_BYTES, "input list")
        except CompileError as error:
            for diagnostic in error.diagnostics:
                report.fail(diagnostic, report.EXIT_USAGE)
            raise SystemExit(report.EXIT_USAGE) from None
        names = data.split(b"\0") if b"\0" in data else data.splitlines()
        out += [Path(os.fsdecode(n)) for n in names if n.strip()]
        lists.append(Path(name[1:]))
    return out, lists


def json_requested(argv: list[str]) -> bool:
    """`--diagnostics json` anywhere in argv: known before argparse reads it, for its own errors."""
    return any(a == "--diagnostics=json" or (a == "--diagnostics" and b == "json")
               for a, b in zip(argv, [*argv[1:], ""]))


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def _positive(text: str) -> float:
    value = _number(text)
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
    value = _number(text)
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a number of seconds, 0 or more, got {text!r}")
    return value


def _jobs(text: str) -> int:
    """-j N: N worker processes; 0 or auto: one per core this process may run on."""
    if text == "auto":
        return 0
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of processes, or auto, got {text!r}") from None
    if not 0 <= value <= 1024:
        raise argparse.ArgumentTypeError(f"expected a number of processes from 0 to 1024, or auto, got {text!r}")
    return value


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a port number, got {text!r}") from None
    if not 0 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"expected a port from 0 to 65535, got {text!r}")
    return value


def _source_options(p):
    p.add_argument("--notation", choices=("auto", "functional", "vertical"), default="auto",
                   help="AZee notation of the input (default: detected)")
    p.add_argument("--lexicon", action="append", type=Path, default=[], metavar="FILE",
                   help="extra lexicon of signs and durations (TOML); may repeat")
    p.add_argument("--rules", action="append", type=Path, default=[], metavar="FILE",
                   help="extra AZee rule definitions (.azee, like templates/); may repeat")
    p.add_argument("--rest", type=_non_negative, default=0.5, metavar="SECONDS",
                   help="neutral face before, between and after utterances (default 0.5)")
    p.add_argument("-q", "--quiet", action="store_true", help="print errors only: no warnings, no summary")


def _schedule_options(p):
    p.add_argument("--link-gap", type=_non_negative, default=0.4, metavar="SECONDS",
                   help="face blocks this close are linked apex to apex (default 0.4)")
    p.add_argument("--combine", type=Path, metavar="TOML",
                   help="combination policies instead of the built-in templates/combine.toml")
    p.add_argument("--blinks", action="store_true",
                   help="a natural blink between each two utterances (none during an eyes-closed rule)")


def _profile_options(p):
    p.add_argument("--profile", metavar="NAME", help="morph profile for the avatar's targets: azee, facs, "
                   "arkit, vrm (default: detected for each mesh)")
    p.add_argument("--profile-file", type=Path, metavar="TOML", help="your own morph profile (docs/avatars.md)")


def _batch_options(p, verb):
    p.add_argument("-j", "--jobs", type=_jobs, default=1, metavar="N",
                   help=f"{verb} N files at once, each in a worker process (default 1: one after the other, in "
                   "this process); 0 or auto: one per core. Diagnostics come out file by file, in the order "
                   "the inputs were given")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="a progress bar on the standard error while several files are "
                   f"{'compiled' if verb == 'compile' else 'checked'} (default: when it is a terminal)")


def _compile_options(p):
    p.add_argument("input", type=Path, nargs="+", help="one or more .azee files; each is compiled on its own, and "
                   "one file's errors do not stop the others. @LIST: the files LIST names, one per line "
                   "(or NUL-separated, as find -print0 writes)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("-o", "--output", metavar="OUT", help="output .glb, or .gltf for one JSON file with the "
                       "buffer embedded; a folder (existing, or ending in /) gets <input name>.glb (default: "
                       "beside the input). With several inputs only a folder")
    where.add_argument("-d", "--output-dir", type=Path, metavar="DIR", help="write each output into the existing "
                       "folder DIR: <input name>.glb (the same as -o DIR/)")
    p.add_argument("--interpolation", choices=("linear", "cubic"), default="linear",
                   help="linear (default): LINEAR keys placed where the curves need them, within 5e-4 of the "
                   "scheduled weights, which every glTF importer plays as written; cubic: CUBICSPLINE keys, "
                   "exact for cubic eases and fewer, for players known to honour their tangents (Blender's "
                   "importer does not)")
    p.add_argument("--sample", type=_positive, metavar="FPS",
                   help="LINEAR keys at a fixed frame rate instead (not within 5e-4 between frames)")
    p.add_argument("--avatar", type=Path, metavar="GLB", help="drive this avatar (.glb or .gltf) instead of "
                   "the built-in bust")
    _profile_options(p)
    p.add_argument("--name", type=_text, default="utterance",
                   help="animation name in the file (default: utterance)")
    p.add_argument("--emit-score", metavar="JSON",
                   help="also write the timed blocks and every morph's keys, traced to their rules (a folder gets "
                   "<input name>.score.json; with several inputs only a folder)")
    deps = p.add_mutually_exclusive_group()
    deps.add_argument("--depfile", metavar="FILE", help="also write a Make rule: the outputs depend on every file "
                      "the compile read (the input, --rules, --lexicon, --combine, --avatar and its buffers, "
                      "--profile-file); with several inputs, one rule per input in FILE")
    deps.add_argument("-MD", dest="md", action="store_true", help="also write that rule beside each output, "
                      "as OUT.d (out/x.glb: out/x.d), as gcc -MD does")
    _batch_options(p, "compile")
    _schedule_options(p)
    _source_options(p)


def _plot_options(p):
    p.add_argument("input", type=Path)
    p.add_argument("-o", "--output", metavar="OUT", help="output .png; a folder (existing, or ending in /) gets "
                   "<input name>.png (default: beside the input)")
    _schedule_options(p)
    _source_options(p)


def _check_options(p):
    p.add_argument("inputs", type=Path, nargs="+", help="one or more .azee files, or @LIST: the files LIST "
                   "names, one per line (or NUL-separated)")
    _batch_options(p, "check")
    _schedule_options(p)
    _source_options(p)


def _avatar_check_options(p):
    p.add_argument("avatar", type=Path, help=".glb or .gltf")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    _profile_options(p)


def _view_options(p):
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
    _profile_options(p)
    p.add_argument("--name", default="utterance", help="animation name in the file (default: utterance)")
    _schedule_options(p)
    _source_options(p)


def _rules_options(p):
    p.add_argument("--check", action="store_true", help="check every rule (the built-in ones and --rules files), "
                   "used or not, and report what is wrong; exit 1 on errors")
    p.add_argument("--rules", action="append", type=Path, default=[], metavar="FILE",
                   help="extra AZee rule definitions (.azee); may repeat")
    p.add_argument("--lexicon", action="append", type=Path, default=[], metavar="FILE",
                   help="extra lexicon of signs and durations (TOML); may repeat")
    p.add_argument("-q", "--quiet", action="store_true", help="do not print warnings")


def _fmt_options(p):
    p.add_argument("input", type=Path)
    p.add_argument("--to", choices=("vertical", "functional"), required=True, help="the notation to print")
    p.add_argument("--notation", choices=("auto", "functional", "vertical"), default="auto",
                   help="AZee notation of the input (default: detected)")
    p.add_argument("-o", "--output", metavar="OUT", help="write here instead of the standard output; a folder "
                   "(existing, or ending in /) gets <input name>.azee")


COMMANDS = {   # name: (add_parser's arguments, what adds the command's own options)
    "compile": (dict(help="compile .azee files to .glb animations"), _compile_options),
    "plot": (dict(help="draw each active morph's weight over time, with the blocks under it (needs matplotlib)"),
             _plot_options),
    "check": (dict(help="report diagnostics only"), _check_options),
    "avatar-check": (dict(help="which AZee morphs an avatar shows exactly, approximately or not"),
                     _avatar_check_options),
    "view": (dict(help="play the animation in a local page, with its score under it; reloads on save",
                  description="Compile, then serve a page on 127.0.0.1 that plays the animation on the "
                  "avatar with its score's blocks and curves under it, and recompiles whenever the input or "
                  "a file it depends on is saved. Ctrl-C stops it."), _view_options),
    "rules": (dict(help="list the rules, their parameters and what they do"), _rules_options),
    "morphs": (dict(help="list the morph set"), None),
    "fmt": (dict(help="print an .azee file in the vertical or functional notation"), _fmt_options),
}


def build_parser(argv: list[str] = ()) -> argparse.ArgumentParser:
    """The parser of every command; or, when argv begins with a command's name, of that one
    alone, which reads it the same (the others' options were 2.3 ms of a one-sign compile)."""
    only = argv[0] if argv and argv[0] in COMMANDS else None
    parser = Parser(
        prog="azeec", description="Compile AZee descriptions of sign-language utterances into glTF 2.0 "
        "facial animation.", epilog=EPILOG, formatter_class=Formatter)
    parser.add_argument("--version", action="version", version=f"azeec {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (about, options) in COMMANDS.items():
        if only not in (None, name):
            continue
        p = sub.add_parser(name, epilog=BATCH_EPILOG if name in ("compile", "check") else EPILOG,
                           formatter_class=Formatter, **about)
        p.add_argument("--diagnostics", choices=FORMATS, default="text",
                       help="text (default): as a compiler prints them; json: one JSON object per line on the "
                       "standard error (docs/diagnostics.md)")
        if options is not None:
            options(p)
    return parser


