"""Run the real glTF consumers in tools/js (Khronos validator, three.js and Babylon.js in
Chromium) from pytest.

Needs node, `npm ci --prefix tools/js` and /usr/bin/chromium (viewers only). When one is
missing the calling test is skipped, unless AZEEC_REQUIRE_JS=1 or AZEEC_REQUIRE_CONSUMERS=1
(set by CI): then it errors (tests/consumers.py).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

from consumers import BABYLON, THREE, VALIDATOR, missing

JS_DIR = Path(__file__).resolve().parent.parent / "tools" / "js"
CHROMIUM = os.environ.get("AZEEC_CHROMIUM", "/usr/bin/chromium")
VIEWER_TIMEOUT_S = 30


ENGINES = {"three": THREE, "babylon": BABYLON}
PACKAGES = {VALIDATOR: ["gltf-validator"], THREE: ["three", "playwright-core"],
            BABYLON: ["@babylonjs/core", "@babylonjs/loaders", "playwright-core"]}


def require_node(need_browser: bool = True, engine: str = "three") -> str:
    """Path of node once the tools are installed; skips (or errors where required) otherwise."""
    consumer = ENGINES[engine] if need_browser else VALIDATOR
    node = shutil.which("node")
    if node is None:
        missing(consumer, "node is not installed (apt-get install -y nodejs npm)")
    for pkg in PACKAGES[VALIDATOR] + (PACKAGES[consumer] if need_browser else []):
        if not (JS_DIR / "node_modules" / pkg / "package.json").exists():
            missing(consumer, f"{pkg} missing in {JS_DIR}/node_modules (run: npm ci --prefix tools/js)")
    if need_browser and not os.access(CHROMIUM, os.X_OK):
        missing(consumer, f"{CHROMIUM} not found (apt-get install -y chromium)")
    return node


def _run(args: list[str], timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run(args, cwd=JS_DIR, capture_output=True, text=True, timeout=timeout)


def validate(paths) -> list[dict]:
    """Khronos validator reports, one per file: {file, numErrors, numWarnings, numInfos, numHints, messages}."""
    paths = [str(Path(p).resolve()) for p in ([paths] if isinstance(paths, (str, os.PathLike)) else paths)]
    proc = _run([require_node(False), "validate.mjs", *paths], timeout=60)
    if proc.returncode not in (0, 1):
        raise RuntimeError(f"validate.mjs failed ({proc.returncode}): {proc.stderr.strip()}")
    return json.loads(proc.stdout)


def _format_messages(report: dict) -> str:
    return "\n".join(
        f"  {m['severity']:7} {m['code']} {m['pointer'] or ''}: {m['message']}" for m in report["messages"]
    )


def assert_valid(path, allow_warnings: bool = False) -> dict:
    """Fail the test when the validator finds errors (or warnings), listing every message."""
    (report,) = validate([path])
    bad = report["numErrors"] + (0 if allow_warnings else report["numWarnings"])
    if bad:
        pytest.fail(
            f"{path}: {report['numErrors']} errors, {report['numWarnings']} warnings\n{_format_messages(report)}",
            pytrace=False,
        )
    return report


def viewer_batch(jobs: list[dict], timeout: float = VIEWER_TIMEOUT_S, engine: str = "three") -> dict:
    """One browser launch for many files, in three.js or Babylon.js.

    jobs: [{file, times, animation=0, render=True, screenshot=None, shotTime=None}]
    returns {renderer, results: [{file, animation, clips, samples, error?}]}.
    Raises if any file failed to load, or came back without a sample at each time asked for
    (a comparison must not pass on a viewer that returned nothing).
    """
    node = require_node(True, engine)
    jobs = [{**j, "file": str(Path(j["file"]).resolve())} for j in jobs]
    with tempfile.TemporaryDirectory(prefix="azeec-jobs-") as tmp:
        jobs_file = Path(tmp) / "jobs.json"
        jobs_file.write_text(json.dumps(jobs))
        # node enforces the timeout itself; ours is only a backstop.
        proc = _run([node, "viewer.mjs", "--jobs", str(jobs_file), "--timeout", str(timeout), "--engine", engine],
                    timeout + 15)
    if proc.returncode != 0:
        raise RuntimeError(f"viewer.mjs failed ({proc.returncode}): {proc.stderr.strip()}")
    out = json.loads(proc.stdout)
    for job, result in zip(jobs, out["results"], strict=True):
        got = [s["time"] for s in result["samples"]]
        if len(got) != len(job["times"]) or not all(s["meshes"] for s in result["samples"]):
            raise RuntimeError(f"viewer.mjs sampled {job['file']} at {len(got)} of {len(job['times'])} times, "
                               "or a sample holds no mesh")
    return out


def viewer_samples(path, times, animation: int = 0, timeout: float = VIEWER_TIMEOUT_S, engine: str = "three") -> dict:
    """{renderer, clips:[{name,duration}], samples:[{time, meshes:[{name, influences:{target: value}}]}]}"""
    out = viewer_batch([{"file": path, "times": list(times), "animation": animation}], timeout, engine)
    return {"renderer": out["renderer"], **out["results"][0]}


def influences(samples: dict, mesh: str | None = None) -> list[dict]:
    """Per sample time, the {target: value} of one mesh (the only one when mesh is None)."""
    rows = []
    for s in samples["samples"]:
        meshes = [m for m in s["meshes"] if mesh is None or m["name"] == mesh]
        if len(meshes) != 1:
            raise KeyError(f"expected one mesh named {mesh!r} at t={s['time']}, got {[m['name'] for m in s['meshes']]}")
        rows.append(meshes[0]["influences"])
    return rows


class PageError(RuntimeError):
    pass


class Page:
    """One headless Chromium page, driven command by command (tools/js/page.mjs), so a test
    can act in the browser, change files, and look again.

        with jsbridge.Page() as page:
            page.goto(url)
            page.wait("() => window.azeecView.ready()")
            page.eval("(t) => window.azeecView.seek(t)", 1.0)
    """

    def __init__(self, width: int = 1280, height: int = 800, timeout: float = VIEWER_TIMEOUT_S):
        node = require_node(True)
        self.timeout = timeout
        env = {**os.environ, "AZEEC_PAGE_WIDTH": str(width), "AZEEC_PAGE_HEIGHT": str(height)}
        self.proc = subprocess.Popen([node, "page.mjs"], cwd=JS_DIR, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, env=env)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()
                self.proc.wait(15)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()

    def _ask(self, cmd: dict, timeout: float | None = None):
        import selectors

        limit = (timeout or self.timeout) + 10
        self.proc.stdin.write(json.dumps(cmd) + "\n")
        self.proc.stdin.flush()
        with selectors.DefaultSelector() as sel:
            sel.register(self.proc.stdout, selectors.EVENT_READ)
            if not sel.select(limit):
                self.proc.kill()
                raise PageError(f"page.mjs gave no answer to {cmd['op']} within {limit} s")
        line = self.proc.stdout.readline()
        if not line:
            raise PageError(f"page.mjs ended: {self.proc.stderr.read().strip()[-2000:]}")
        answer = json.loads(line)
        if not answer["ok"]:
            raise PageError(f"{cmd['op']}: {answer['error']}")
        return answer["value"]

    def goto(self, url: str):
        return self._ask({"op": "goto", "url": url})

    def eval(self, js: str, arg=None):
        return self._ask({"op": "eval", "js": js, "arg": arg})

    def wait(self, js: str, arg=None, timeout: float = 20):
        """Until js(arg) is truthy in the page; its value."""
        return self._ask({"op": "wait", "js": js, "arg": arg, "timeout": timeout}, timeout)

    def click(self, selector: str):
        return self._ask({"op": "click", "selector": selector})

    def press(self, key: str):
        return self._ask({"op": "press", "key": key})

    def select(self, selector: str, value: str):
        return self._ask({"op": "select", "selector": selector, "value": value})

    def mouse(self, steps: list):
        return self._ask({"op": "mouse", "steps": steps})

    def box(self, selector: str) -> dict | None:
        return self._ask({"op": "box", "selector": selector})

    def screenshot(self, path) -> str:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        return self._ask({"op": "screenshot", "path": str(Path(path).resolve())})

    def log(self) -> dict:
        """{errors: [page errors], requests: [every URL asked for]}, since the last goto"""
        return self._ask({"op": "log"})
