"""`azeec view`: compile, then serve the page until Ctrl-C (or write it as one file)."""
from __future__ import annotations

import signal
import sys
import threading
from pathlib import Path

from azeec.base.diagnostics import Diagnostic
from azeec.base.diagnostics import codes as diag
from azeec.base.diagnostics.render import as_json, render
from azeec.compiler import Options
from azeec.view.session import Attempt, Session
from azeec.view.watch import Watcher

EXIT_OK, EXIT_INPUT, EXIT_USAGE, EXIT_OUTPUT = 0, 1, 2, 3
_as_json = {"on": False}   # --diagnostics json: the standard error holds only JSON lines


def _say(text: str, stream=None) -> None:
    if _as_json["on"] and stream is None:
        return
    try:
        print(text, file=stream or sys.stderr, flush=True)
    except (BrokenPipeError, ValueError):   # nobody reads the terminal any more; the page still shows
        pass


def _report(attempt: Attempt, quiet: bool) -> None:
    for d in attempt.diagnostics:
        if quiet and d.severity != "error":
            continue
        _fail(d.json) if _as_json["on"] else _say(d.text)


def _fail(line: str) -> None:
    try:
        print(line, file=sys.stderr, flush=True)
    except (BrokenPipeError, ValueError):
        pass


def _diagnostic(d: Diagnostic) -> None:
    _fail(as_json(d) if _as_json["on"] else render(d))


def run(source: Path, options: Options, port: int, static: Path | None, quiet: bool = False,
        open_browser: bool = False, inputs: list[Path] = (), diagnostics: str = "text") -> int:
    _as_json["on"] = diagnostics == "json"
    session = Session(source, options)
    if static is not None:
        return _write_static(session, static, quiet, inputs)
    from azeec.view.server import PortError, ViewServer

    try:
        server = ViewServer(session, port)
    except PortError as exc:
        hint = (f"port {exc.free} is free: add --port {exc.free} (or --port 0 for any free port)" if exc.free
                else "choose another port with --port (0 picks a free one)")
        _diagnostic(diag.port_taken(port=exc.port, why=exc.reason, hint=hint))
        return EXIT_OUTPUT
    stop_on_term = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _interrupt) if stop_on_term else None
    try:
        watcher = Watcher(session.dependencies())
        attempt = session.build()
        _report(attempt, quiet)
        if not attempt.ok:
            _say(f"azeec: {source} has errors; the page shows them and waits for a fix")
        server.watch(watcher, lambda a, changed: _rebuilt(a, changed, source, quiet))
        _say(f"azeec: serving {source} at {server.url} (Ctrl-C to stop)", sys.stdout)
        if open_browser:
            import webbrowser
            webbrowser.open(server.url)
        server.serve_forever(poll_interval=0.25)
    except KeyboardInterrupt:
        _say("azeec: view stopped")
    finally:
        server.close()
        if stop_on_term:
            signal.signal(signal.SIGTERM, previous)
    return EXIT_OK


def _interrupt(signum, frame):
    """SIGTERM (a service manager, `timeout`) stops the page as Ctrl-C does."""
    raise KeyboardInterrupt


def _rebuilt(attempt: Attempt, changed: list[Path], source: Path, quiet: bool) -> None:
    names = ", ".join(str(p) for p in changed[:3]) + (f" and {len(changed) - 3} more" if len(changed) > 3 else "")
    _say(f"azeec: {names} changed: build {attempt.version}")
    _report(attempt, quiet)
    if attempt.ok:
        _say(f"azeec: build {attempt.version} compiled in {attempt.seconds * 1000:.0f} ms; the page reloads")
    else:
        _say(f"azeec: build {attempt.version} has errors; the page keeps the last good animation")


def _write_static(session: Session, output: Path, quiet: bool, inputs: list[Path]) -> int:
    from azeec.base.output import same_file, write_atomic
    from azeec.view.page import static_html

    if any(same_file(p, output) for p in inputs):
        _diagnostic(diag.overwrite_input(output=output))
        return EXIT_USAGE
    attempt = session.build()
    _report(attempt, quiet)
    if not attempt.ok:
        return EXIT_INPUT
    try:
        # no clock in the file: the same input gives the same bytes
        state = {**session.state(), "seconds": None, "finished": None}
        write_atomic(output, static_html(state, session.good.glb))
    except OSError as exc:
        _diagnostic(diag.cannot_write(path=exc.filename or output, why=exc.strerror or exc))
        return EXIT_OUTPUT
    return EXIT_OK
