"""Shared helpers: compile through the real CLI, read the file back. The test session has
a cache of its own (docs/cache.md), unless the developer chose one with AZEEC_CACHE_DIR."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from azeec.cli.app import main
from azeec.dev.inspect import read_glb, weight_tracks

ROOT = Path(__file__).resolve().parent.parent


SESSION_CACHE: Path | None = None   # the session's own cache folder, when conftest made it


def pytest_configure(config):
    """Before any test (or a module it imports) reads the cache: a fresh folder for this
    session, so a run neither reads nor fills the developer's ~/.cache/azeec. Child
    processes (`python -m azeec`) inherit it through the environment."""
    global SESSION_CACHE
    if "AZEEC_CACHE_DIR" not in os.environ:
        SESSION_CACHE = Path(tempfile.mkdtemp(prefix="azeec-cache-"))
        os.environ["AZEEC_CACHE_DIR"] = str(SESSION_CACHE)


def pytest_unconfigure(config):
    if SESSION_CACHE is not None:
        shutil.rmtree(SESSION_CACHE, ignore_errors=True)
        os.environ.pop("AZEEC_CACHE_DIR", None)


class Compiled:
    def __init__(self, path: Path, code: int):
        self.path = path
        self.code = code
        self.data = path.read_bytes() if code == 0 else None

    def track(self, animation: int = 0):
        doc, blob = read_glb(self.data)
        (track,) = weight_tracks(doc, blob, animation)
        return track

    def weights(self, t: float) -> dict[str, float]:
        return self.track().weights(t)

    def document(self):
        return read_glb(self.data)[0]


@pytest.fixture
def compile_azee(tmp_path):
    """compile_azee(source, *options, name=...) -> Compiled, via azeec's CLI entry point."""
    def run(source: str, *options: str, name: str = "utterance") -> Compiled:
        src = tmp_path / f"{name}.azee"
        src.write_text(source, encoding="utf-8")
        out = tmp_path / f"{name}.glb"
        code = main(["compile", str(src), "-o", str(out), *options])
        return Compiled(out, code)
    return run


def cli(*args) -> tuple[int, str]:
    """azeec's entry point in this process: (exit code, what it printed on stderr)."""
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:
            code = exc.code
    return code, err.getvalue()


def run_cli(*args: str, cwd: Path | None = None, input_text: str | None = None) -> subprocess.CompletedProcess:
    """azeec as a user runs it: a separate process."""
    return subprocess.run([sys.executable, "-m", "azeec", *args], capture_output=True, text=True,
                          cwd=cwd, input=input_text, timeout=120)


# -- what the real consumers did: the last lines of every run ----------------------------------

def _consumer_skips(terminalreporter) -> list[tuple[str, str]]:
    """(test, reason) of every test skipped because a real consumer could not run."""
    from consumers import SKIPPED_AS
    found = []
    for report in terminalreporter.stats.get("skipped", []):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        reason = reason.removeprefix("Skipped: ")
        if reason.startswith(SKIPPED_AS):
            found.append((report.nodeid, reason[len(SKIPPED_AS) + 2:]))
    return found


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    from consumers import COMPARED
    write = terminalreporter.write_line
    terminalreporter.section("real consumers")
    for consumer, c in sorted(COMPARED.items()):
        write(f"{consumer}: {c.files} files x {c.times}+ times, {c.values:,} weights compared, "
              f"worst {c.worst:.2e} from the scheduler")
    skipped = _consumer_skips(terminalreporter)
    if not skipped:
        write("no real-consumer check was skipped")
        return
    by_reason: dict[str, list[str]] = {}
    for test, reason in skipped:
        by_reason.setdefault(reason, []).append(test)
    write(f"{len(skipped)} real-consumer checks were SKIPPED (CI sets AZEEC_REQUIRE_CONSUMERS=1, where they fail):",
          yellow=True, bold=True)
    for reason, tests in by_reason.items():
        write(f"  {reason}: {len(tests)} tests, e.g. {tests[0]}", yellow=True)


def pytest_sessionfinish(session, exitstatus):
    """Where every consumer is required, a consumer check that was skipped anyway fails the run."""
    import os
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    if os.environ.get("AZEEC_REQUIRE_CONSUMERS") == "1" and reporter is not None and _consumer_skips(reporter):
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
