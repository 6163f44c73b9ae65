"""One input compiled again on every save: the last attempt, with its diagnostics as
the terminal prints them, and the last good result, which the page keeps showing
while the input has errors."""
from __future__ import annotations

import json
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from azeec.compiler import Options, compile_file
from azeec.base.diagnostics import CompileError, Diagnostic, Sources
from azeec.base.diagnostics import codes as diag
from azeec.base.diagnostics.render import as_json, render


@dataclass(frozen=True)
class Shown:
    """A diagnostic as the terminal shows it (azeec.base.diagnostics.render), and as a JSON line."""
    severity: str
    code: str
    text: str
    json: str


@dataclass(frozen=True)
class Good:
    version: int
    glb: bytes
    score: dict          # azeec.pipeline.trace.score_doc, with source lines and rendered diagnostics


@dataclass(frozen=True)
class Attempt:
    version: int
    ok: bool
    diagnostics: tuple[Shown, ...]
    seconds: float
    finished: float      # wall clock, for the page's "compiled at"

    @property
    def errors(self) -> int:
        return sum(d.severity == "error" for d in self.diagnostics)

    @property
    def warnings(self) -> int:
        return sum(d.severity == "warning" for d in self.diagnostics)


def _shown(diagnostics: list[Diagnostic], sources: Sources) -> tuple[Shown, ...]:
    return tuple(_one(d, sources) for d in diagnostics)


def _one(d: Diagnostic, sources: Sources | None = None) -> Shown:
    return Shown("error" if d.is_error else d.severity.value, d.code or "internal", render(d, sources), as_json(d))


def _failure(exc: BaseException) -> Shown:
    """What azeec's command line says for a failure that is not a diagnostic."""
    if isinstance(exc, RecursionError):
        return _one(diag.nests_too_deeply())
    if isinstance(exc, MemoryError):
        return _one(diag.out_of_memory_serving())
    return _one(diag.internal(kind=type(exc).__name__, text=str(exc),
                              notes=("this is a bug in azeec; set AZEEC_DEBUG=1 for details",)))


class Session:
    def __init__(self, source: Path, options: Options):
        self.source = source
        self.options = options
        self.attempt: Attempt | None = None
        self.good: Good | None = None
        self.changed = threading.Condition()
        self._building = threading.Lock()
        self._state_json: tuple[int, bytes] | None = None

    def build(self) -> Attempt:
        """Compile the input now; a good result replaces the one shown, a failed one does not."""
        from azeec.base.limits import run_deep
        from azeec.pipeline.trace import score_doc

        with self._building:
            sources = Sources()
            began = time.perf_counter()
            glb = score = None
            try:
                result = run_deep(compile_file, self.source, self.options, sources)
                score = score_doc(result, sources)
                glb = result.glb
                shown = _shown(result.diagnostics, sources)
            except CompileError as exc:
                shown = _shown(exc.diagnostics, sources)
            except Exception as exc:    # a bug must not stop the page; it says so instead
                if os.environ.get("AZEEC_DEBUG"):
                    raise
                shown = (_failure(exc),)
            with self.changed:
                version = self.attempt.version + 1 if self.attempt else 1
                self.attempt = Attempt(version, glb is not None, shown, time.perf_counter() - began, time.time())
                if glb is not None:
                    self.good = Good(version, glb, score)
                self.changed.notify_all()
            return self.attempt

    def wait(self, seen: int, timeout: float, stop=lambda: False) -> int:
        """The attempt's version once it is newer than `seen` (or on stop(), or after timeout)."""
        with self.changed:
            self.changed.wait_for(lambda: stop() or (self.attempt is not None and self.attempt.version > seen),
                                  timeout)
            return self.attempt.version if self.attempt else 0

    def wake(self) -> None:
        """Let every wait() look at its stop condition again."""
        with self.changed:
            self.changed.notify_all()

    def state(self) -> dict:
        """What the page fetches: the last attempt, and the good result it shows."""
        with self.changed:
            attempt, good = self.attempt, self.good
        return {
            "source": str(self.source),
            "version": attempt.version if attempt else 0,
            "ok": bool(attempt and attempt.ok),
            "seconds": round(attempt.seconds, 4) if attempt else None,
            "finished": attempt.finished if attempt else None,
            "diagnostics": [{"severity": d.severity, "code": d.code, "text": d.text}
                            for d in (attempt.diagnostics if attempt else ())],
            "good": {"version": good.version, "score": good.score} if good else None,
        }

    def state_json(self) -> bytes:
        """state() as the page fetches it, encoded once per build (a long score's keys are large)."""
        version = self.attempt.version if self.attempt else 0
        cached = self._state_json
        if cached is None or cached[0] != version:
            cached = (version, json.dumps(self.state(), ensure_ascii=False, allow_nan=False).encode("utf-8"))
            self._state_json = cached
        return cached[1]

    def dependencies(self) -> list[Path]:
        """Every file a compile reads: the input, the user's lexicons, rules, combination,
        avatar (and a .gltf's own files) and profile, and azeec's shipped data."""
        from azeec.base.resources import data, data_files

        o = self.options
        files = [self.source, *o.lexicons, *o.rules, *(p for p in (o.combine, o.avatar, o.profile_file) if p)]
        if o.avatar is not None and o.avatar.suffix.lower() == ".gltf":
            files += _gltf_files(o.avatar)
        shipped = [("templates", ".azee"), ("templates", ".toml"), ("morphsets", ".toml")]
        if o.avatar is None:
            shipped.append(("avatars", ".glb"))
        for folder, suffix in shipped:
            try:
                files += [f for f in data_files(folder, suffix) if isinstance(f, Path)]
            except OSError:
                pass
        profiles = data("morphsets").joinpath("profiles")
        if isinstance(profiles, Path) and profiles.is_dir():
            files += sorted(profiles.glob("*.toml"))
        return list(dict.fromkeys(Path(f) for f in files))


def _gltf_files(path: Path) -> list[Path]:
    """The buffers and images a .gltf names by relative URI (the others are refused by the compile)."""
    from urllib.parse import unquote

    try:
        doc = json.loads(path.read_text("utf-8"))
    except (OSError, ValueError):
        return []
    if not isinstance(doc, dict):
        return []
    items = [i for key in ("buffers", "images") if isinstance(doc.get(key), list) for i in doc[key]]
    found = []
    for item in items:
        uri = item.get("uri") if isinstance(item, dict) else None
        if isinstance(uri, str) and uri and ":" not in uri and not uri.startswith("/"):
            found.append(path.parent / unquote(uri))
    return found
