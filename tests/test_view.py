"""`azeec view`: the server's boundaries (host, paths, port), the live page in headless
Chromium (weights read back from three.js against the scheduler, the timeline, the block
panel, live reload with diagnostics), and the self-contained --static page from file://."""
from __future__ import annotations

import contextlib
import fnmatch
import http.client
import json
import os
import re
import selectors
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import jsbridge
from azeec.compiler import Options, compile_file
from azeec.base.diagnostics import CompileError, Sources
from azeec.base.diagnostics.render import render

ROOT = Path(__file__).resolve().parent.parent
SHOTS = ROOT / "out" / "view"
STATIC = ROOT / "azeec" / "view" / "static"
EXAMPLE = ROOT / "examples" / "big-threatening.azee"
TOLERANCE = 1e-3
READY = "() => window.azeecView && window.azeecView.ready()"


# ---------------------------------------------------------------- helpers


class Served:
    """`azeec view` as a user runs it, in its own process, on a free port."""

    def __init__(self, folder: Path, source: str, *args: str):
        self.folder = folder
        # the terminal to a file: a pipe nobody reads until the end could fill and stall the server
        self.terminal = tempfile.TemporaryFile("w+")
        self.proc = subprocess.Popen([sys.executable, "-m", "azeec", "view", source, "--port", "0", *args],
                                     cwd=folder, stdout=subprocess.PIPE, stderr=self.terminal, text=True)
        line = _readline(self.proc.stdout, 90)
        found = re.search(r"http://127\.0\.0\.1:(\d+)/", line or "")
        if not found:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"no URL from azeec view: {line!r} {self._read()}")
        self.url, self.port = found.group(0), int(found.group(1))
        self.stderr = ""

    def _read(self) -> str:
        self.terminal.seek(0)
        return self.terminal.read()

    def stop(self, sig=signal.SIGINT) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            self.proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.communicate()
            raise AssertionError("azeec view did not stop within 15 s")
        finally:
            self.stderr = self._read()
            self.terminal.close()
        return self.proc.returncode


def _readline(stream, timeout: float) -> str | None:
    with selectors.DefaultSelector() as sel:
        sel.register(stream, selectors.EVENT_READ)
        if not sel.select(timeout):
            return None
    return stream.readline()


@contextlib.contextmanager
def served(folder: Path, source: str = "u.azee", *args: str):
    server = Served(folder, source, *args)
    try:
        yield server
    finally:
        code = server.stop()
        assert "Traceback" not in server.stderr, server.stderr
        assert code == 0, server.stderr


@pytest.fixture(scope="module")
def page():
    with jsbridge.Page() as p:
        yield p


def open_page(page, url: str, version: int | None = None):
    page.goto(url)
    page.wait(READY, timeout=30)
    if version is not None:
        page.wait("(v) => window.azeecView.version() === v", version)


def expected(path: Path, options: Options = Options()):
    return compile_file(path, options, export=False).timeline


def compare_weights(page, timeline, times) -> tuple[int, int, float]:
    """Scrub the page to each time; (comparisons, of which moving, worst gap) against the scheduler."""
    count = moving = 0
    worst = 0.0
    for t in times:
        landed = page.eval("(t) => window.azeecView.seek(t)", float(t))
        assert landed == pytest.approx(t, abs=1e-9)
        want = timeline.weights(landed)
        for mesh in page.eval("() => window.azeecView.influences()"):
            for name, value in mesh["influences"].items():
                w = want.get(name, 0.0)
                worst = max(worst, abs(value - w))
                count += 1
                moving += w > 0.05
    return count, moving, worst


def request(port: int, target: str, host: str | None = "default", method: str = "GET", extra_hosts=()):
    """A raw request: the target is sent exactly as given."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    conn.putrequest(method, target, skip_host=True, skip_accept_encoding=True)
    if host == "default":
        host = f"127.0.0.1:{port}"
    if host is not None:
        conn.putheader("Host", host)
    for h in extra_hosts:
        conn.putheader("Host", h)
    conn.endheaders()
    response = conn.getresponse()
    body = response.read()
    conn.close()
    return response.status, body, response


@pytest.fixture
def server(tmp_path):
    """An in-process server on a free port (for raw HTTP tests), stopped after the test."""
    from azeec.view.server import ViewServer
    from azeec.view.session import Session

    src = tmp_path / "u.azee"
    src.write_text("big-threatening(hot())\n")
    session = Session(src, Options())
    assert session.build().ok
    srv = ViewServer(session, 0)
    thread = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    yield srv
    srv.shutdown()
    srv.close()
    thread.join(5)


# ---------------------------------------------------------------- the score document


def test_score_document_only_gains_fields():
    from azeec.pipeline.trace import score_doc

    sources = Sources()
    result = compile_file(ROOT / "examples" / "multi-vertical-side-info.azee", sources=sources, export=False)
    plain, traced = score_doc(result), score_doc(result, sources)
    # the fields --emit-score always had, with the same values
    for doc in (plain, traced):
        for old, block in zip(result.score.blocks, doc["blocks"]):
            assert {"label", "kind", "rule", "start", "end", "origin", "defined_at", "path", "motion", "morphs"} <= set(block)
            assert (block["label"], block["rule"], block["origin"]) == (old.label, old.rule, str(old.origin))
    # source lines: the line each block's span points at
    lines = (ROOT / "examples" / "multi-vertical-side-info.azee").read_text().splitlines()
    for block, old in zip(traced["blocks"], result.score.blocks):
        assert block["origin_line"] == lines[old.origin.line - 1]
        assert block["defined_line"] == sources.line(old.defined_at.file, old.defined_at.line)
    # intermediate blocks: one per linked second block, spanning first apex end -> second apex start
    motions = {m.block.label: m for m in result.timeline.motions}
    assert sum(len(i["from"]) for i in traced["intermediates"]) == len(traced["links"]) == 2
    for link in traced["intermediates"]:
        second = traced["blocks"][link["to"]]
        assert link["end"] == pytest.approx(second["apex"][0])
        assert link["start"] == pytest.approx(min(motions[traced["blocks"][i]["label"]].apex_end for i in link["from"]))
        for i in link["from"]:
            assert [traced["blocks"][i]["label"], second["label"]] in traced["links"]
    assert traced["utterances"] == [[0.5, 3.35]]


def test_score_document_renders_diagnostics_as_the_terminal():
    from azeec.pipeline.trace import score_doc

    sources = Sources()
    src = ROOT / "examples" / "big-threatening.azee"
    result = compile_file(src, Options(rest=0.5), sources=sources, export=False)
    doc = score_doc(result, sources)
    assert [d["rendered"] for d in doc["diagnostics"]] == [render(d, sources) for d in result.diagnostics]


# ---------------------------------------------------------------- the server's boundaries


def test_server_answers_only_requests_for_localhost(server):
    port = server.port
    assert request(port, "/", f"127.0.0.1:{port}")[0] == 200
    assert request(port, "/", f"localhost:{port}")[0] == 200
    assert request(port, "/", f"LOCALHOST:{port}")[0] == 200
    refused = [f"evil.example:{port}", "evil.example", f"127.0.0.1:{port + 1}", "localhost", "127.0.0.1",
               f"127.0.0.2:{port}", f"localhost.evil.example:{port}", f"[::1]:{port}", ""]
    for host in refused:
        status, body, _ = request(port, "/api/build", host)
        assert status == 403, host
        assert b"big-threatening" not in body
    assert request(port, "/", None)[0] == 403                                   # no Host at all
    assert request(port, "/", extra_hosts=[f"evil.example:{port}"])[0] == 403   # two Hosts


def test_server_serves_only_the_page_and_the_result(server, tmp_path):
    port = server.port
    secret = tmp_path / "secret.txt"
    secret.write_text("the contents of a private file")
    source = (tmp_path / "u.azee").resolve()
    shipped = {"/static/view.js": STATIC / "view.js", "/static/view.css": STATIC / "view.css",
               "/static/three.js": STATIC / "three.js", "/static/three-LICENSE": STATIC / "three-LICENSE"}
    for path, file in shipped.items():
        status, body, response = request(port, path)
        assert (status, body) == (200, file.read_bytes()), path
        assert response.getheader("X-Content-Type-Options") == "nosniff"
    status, html, response = request(port, "/")
    assert status == 200 and b'type="importmap"' in html
    assert "default-src 'none'" in response.getheader("Content-Security-Policy")
    status, glb, response = request(port, "/api/result.glb")
    assert status == 200 and glb == server.session.good.glb and glb[:4] == b"glTF"
    assert request(port, f"/api/result.glb?v={server.session.good.version + 1}")[0] == 409
    state = json.loads(request(port, "/api/build")[1])
    assert state["ok"] and state["good"]["score"]["blocks"][0]["rule"] == "big-threatening"

    tries = [
        "/secret.txt", "/u.azee", "/static/../secret.txt", "/static/../../etc/passwd", "/static/..%2fview.js",
        "/static/%2e%2e/%2e%2e/etc/passwd", "/%2e%2e/secret.txt", "/static/%2E%2E/u.azee", "/static/.%2e/u.azee",
        "/static/..\\..\\secret.txt", "/static/view.js/..", "/static/", "/static", "/static/view.js%00",
        "/static/view.js%00.png", "/static/VIEW.JS", "/static/./view.js", "/static//view.js", "/etc/passwd",
        "//etc/passwd", f"/{source}", f"/{secret.resolve()}", str(secret.resolve()), "/static/" + str(secret.resolve()),
        "/api/../static/view.js", "/api/result.glb/../../secret.txt", "/%2fetc%2fpasswd", "/..", "/.", "/~",
        "/static/index.html", "/index.html", "/api/events/../build", "/static/__init__.py", "/view/page.py",
        f"http://127.0.0.1:{port}/secret.txt", f"http://127.0.0.1:{port}/static/view.js", "*",
    ]
    for target in tries:
        status, body, _ = request(port, target)
        assert status in (400, 404), (target, status)
        assert b"private file" not in body and b"big-threatening(hot())" not in body, target
    assert len(tries) == 38
    for method in ("POST", "PUT", "DELETE", "OPTIONS"):
        status, body, _ = request(port, "/api/build", method=method)
        assert status == 501, method


def test_a_taken_port_is_a_clear_error_with_the_next_free_one(tmp_path):
    (tmp_path / "u.azee").write_text("big-threatening(hot())\n")
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        proc = subprocess.run([sys.executable, "-m", "azeec", "view", "u.azee", "--port", str(port)],
                              cwd=tmp_path, capture_output=True, text=True, timeout=60)
        assert proc.returncode == 3
        assert "Traceback" not in proc.stderr
        assert f"azeec: error[E306]: cannot serve on 127.0.0.1:{port}: Address already in use" in proc.stderr
        suggested = int(re.search(r"port (\d+) is free: add --port (\d+)", proc.stderr).group(1))
        assert suggested > port
        with socket.socket() as probe:     # the suggestion is real: that port can be listened on
            probe.bind(("127.0.0.1", suggested))


def test_bad_ports_are_usage_errors(tmp_path):
    for bad in ("-1", "65536", "http"):
        proc = subprocess.run([sys.executable, "-m", "azeec", "view", "u.azee", "--port", bad],
                              cwd=tmp_path, capture_output=True, text=True, timeout=60)
        assert proc.returncode == 2 and "--port" in proc.stderr and "Traceback" not in proc.stderr


def test_ctrl_c_and_sigterm_stop_it_cleanly(tmp_path):
    (tmp_path / "u.azee").write_text("big-threatening(hot())\n")
    for sig in (signal.SIGINT, signal.SIGTERM):
        server = Served(tmp_path, "u.azee")
        assert request(server.port, "/")[0] == 200
        events = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)   # a page listening
        events.request("GET", "/api/events")
        assert events.getresponse().status == 200
        began = time.monotonic()
        assert server.stop(sig) == 0
        assert time.monotonic() - began < 5
        assert "azeec: view stopped" in server.stderr and "Traceback" not in server.stderr
        events.close()
        with pytest.raises(OSError):
            socket.create_connection(("127.0.0.1", server.port), timeout=2).close()


def test_a_broken_input_still_serves_the_page_with_its_errors(tmp_path):
    (tmp_path / "u.azee").write_text("big-threatening(hot(\n")
    with served(tmp_path) as s:
        state = json.loads(request(s.port, "/api/build")[1])
        assert state["ok"] is False and state["good"] is None
        assert state["diagnostics"][0]["text"].startswith("u.azee:1:21: error[E002]")
        assert request(s.port, "/api/result.glb")[0] == 404
    assert "error[E002]" in s.stderr and "the page shows them and waits for a fix" in s.stderr


def test_watcher_sees_saves_in_place_and_by_rename(tmp_path):
    from azeec.view.watch import Watcher

    a, b = tmp_path / "a.azee", tmp_path / "b.toml"
    a.write_text("one")
    watcher = Watcher([a, b], settle=0.01)
    assert watcher.changed() == []
    a.write_text("two, longer")
    assert watcher.changed() == [a]
    assert watcher.changed() == []
    tmp = tmp_path / "a.tmp"
    tmp.write_text("three")
    os.replace(tmp, a)                        # how many editors save
    assert watcher.changed() == [a]
    b.write_text("appears")                   # a file that did not exist yet
    assert watcher.changed() == [b]
    b.unlink()
    assert watcher.changed() == [b]


def test_session_watches_every_file_the_compile_reads(tmp_path):
    from azeec.view.session import Session

    files = {name: tmp_path / name for name in ("u.azee", "lex.toml", "r.azee", "c.toml", "p.toml", "a.gltf")}
    (tmp_path / "a.gltf").write_text(json.dumps({"asset": {"version": "2.0"}, "buffers": [{"uri": "a%20b.bin"},
                                                 {"uri": "data:,x"}], "images": [{"uri": "skin.png"}]}))
    options = Options(lexicons=(files["lex.toml"],), rules=(files["r.azee"],), combine=files["c.toml"],
                      profile_file=files["p.toml"], avatar=files["a.gltf"])
    deps = Session(files["u.azee"], options).dependencies()
    for path in files.values():
        assert path in deps
    assert tmp_path / "a b.bin" in deps and tmp_path / "skin.png" in deps
    assert any(p.name == "facial.azee" for p in deps) and any(p.name == "combine.toml" for p in deps)
    assert not any(p.name == "makehuman-bust.glb" for p in deps)      # --avatar replaces it
    assert any(p.name == "makehuman-bust.glb" for p in Session(files["u.azee"], Options()).dependencies())


def test_static_output_is_refused_over_an_input_and_not_written_for_a_broken_one(tmp_path):
    src = tmp_path / "u.azee"
    src.write_text("big-threatening(hot())\n")
    proc = subprocess.run([sys.executable, "-m", "azeec", "view", "u.azee", "--static", "u.azee"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "error[E303]" in proc.stderr
    assert src.read_text() == "big-threatening(hot())\n"
    src.write_text("big-threatening(hot(\n")
    proc = subprocess.run([sys.executable, "-m", "azeec", "view", "u.azee", "--static", "out.html"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and "u.azee:1:21: error[E002]" in proc.stderr
    assert not (tmp_path / "out.html").exists()


def test_vendored_three_is_the_pinned_build(tmp_path):
    """The shipped bundle is what tools/js/vendor-three.mjs makes of npm three 0.187.0, byte for byte."""
    node = jsbridge.require_node(False)
    pinned = json.loads((ROOT / "tools" / "js" / "package.json").read_text())["dependencies"]["three"]
    installed = json.loads((ROOT / "tools" / "js" / "node_modules" / "three" / "package.json").read_text())
    assert pinned == installed["version"] == "0.187.0"
    proc = subprocess.run([node, "vendor-three.mjs", str(tmp_path)], cwd=ROOT / "tools" / "js",
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    for name in ("three.js", "three-LICENSE"):
        assert (tmp_path / name).read_bytes() == (STATIC / name).read_bytes(), f"run `make vendor`: {name} is stale"
    assert "MIT" in (STATIC / "three-LICENSE").read_text() and b"three.js 0.187.0" in (STATIC / "three.js").read_bytes()[:200]


def test_the_page_ships_with_the_package():
    import tomllib
    from azeec.view.page import FILES, served_assets

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert {"azeec.view", "azeec.view.static"} <= set(project["tool"]["setuptools"]["packages"])
    shipped = project["tool"]["setuptools"]["package-data"]["azeec.view.static"]
    assert all(any(fnmatch.fnmatch(name, pattern) for pattern in shipped) for name in ("index.html", *FILES))
    assets = served_assets()
    assert sorted(assets) == sorted(["/", *(f"/static/{n}" for n in FILES)])
    # nothing in the page reaches out: every script and style it loads is served from itself
    html = assets["/"].data.decode()
    assert re.findall(r'(?:src|href)="([^"]+)"', html) == ["data:,", "/static/view.css", "/static/view.js"]
    assert re.findall(r"https?://[^'\"\s]*", (STATIC / "view.js").read_text()) == ["http://www.w3.org/2000/svg"]


# ---------------------------------------------------------------- the page, in a real browser


def test_the_page_plays_big_threatening_and_matches_the_scheduler(page):
    """`azeec view examples/big-threatening.azee`, as the README says."""
    timeline = expected(EXAMPLE)
    with served(ROOT, "examples/big-threatening.azee") as s:
        open_page(page, s.url, 1)
        assert page.log()["errors"] == []
        assert "SwiftShader" in page.eval("() => window.azeecView.renderer()")

        # the MENACE and GRIN face blocks sit under the sign hot, labelled with their rule
        hot = page.box(".lane[data-track=signs] .block[data-rule=hot]")
        faces = page.eval("""() => [...document.querySelectorAll('.lane[data-track=face] .block')]
            .map((b) => ({label: b.dataset.label, rule: b.dataset.rule, text: b.textContent, ref: b.dataset.ref}))""")
        assert [f["label"] for f in faces] == ["MENACE.FACE", "GRIN.FACE"]
        for face in faces:
            assert face["rule"] == "big-threatening" and face["text"].startswith("big-threatening")
            box = page.box(f".block[data-ref='{face['ref']}']")
            assert box["y"] > hot["y"] + hot["height"] - 1                          # under it
            assert box["x"] < hot["x"] + hot["width"] and box["x"] + box["width"] > hot["x"]   # at the same time
        assert page.eval("() => [...document.querySelectorAll('.lane')].map((l) => l.dataset.track)") == \
            ["signs", "face", "face"]                    # no intermediate, head or eyes track in this score

        # scrubbed to times across the utterance, three.js's weights are the scheduler's
        duration = timeline.duration
        times = list(np.round(np.linspace(0.0, duration, 41), 4)) + [0.77, 1.1, 1.3]
        count, moving, worst = compare_weights(page, timeline, times)
        assert count >= len(times) * 94 and moving >= 100, (count, moving)
        assert worst < TOLERANCE, worst

        # scrubbing with the mouse on the ruler
        ruler = page.box("#ruler .area")
        for frac in (0.35, 0.52):
            x = ruler["x"] + frac * ruler["width"]
            y = ruler["y"] + ruler["height"] / 2
            page.mouse([["move", ruler["x"] + 5, y], ["down"], ["move", x - 40, y], ["move", x, y], ["up"]])
            landed = page.eval("() => window.azeecView.time()")
            assert landed == pytest.approx(frac * duration, abs=duration / ruler["width"])
            c, m, w = compare_weights(page, timeline, [landed])
            assert c > 0 and m > 0 and w < TOLERANCE
        playhead = page.box("#playhead")
        assert playhead["x"] == pytest.approx(ruler["x"] + 0.52 * ruler["width"], abs=2)

        # zoomed in, the playhead stays where it was on screen and the mouse still scrubs to the time under it
        page.click("#zoom-in")
        page.click("#zoom-in")
        zoomed = page.box("#ruler .area")
        assert zoomed["width"] == pytest.approx(4 * ruler["width"], rel=0.01)
        assert page.box("#playhead")["x"] == pytest.approx(playhead["x"], abs=2)
        view = page.box("#scroll")
        x, y = view["x"] + 0.7 * view["width"], zoomed["y"] + zoomed["height"] / 2
        page.mouse([["move", x, y], ["down"], ["up"]])
        landed = page.eval("() => window.azeecView.time()")
        assert landed == pytest.approx((x - zoomed["x"]) / zoomed["width"] * duration, abs=duration / zoomed["width"])
        c, m, w = compare_weights(page, timeline, [landed])
        assert c > 0 and w < TOLERANCE
        page.click("#zoom-fit")
        assert page.box("#ruler .area")["width"] == pytest.approx(ruler["width"], abs=1)

        # the curves drawn for the selected block are the scheduler's curves
        selected = page.eval("() => document.getElementById('panel').dataset.ref")
        assert selected == "block:0"     # the first face block, MENACE
        morphs = page.eval("() => [...document.querySelectorAll('#plot polyline')].map((p) => p.dataset.morph)")
        assert morphs == ["AU4", "AU7", "AU9", "AU17", "AU23"]
        gaps = [abs(page.eval(f"(t) => window.azeecView.curve('{m}', t)", float(t)) - timeline.weights(t)[m])
                for m in morphs for t in times]
        assert len(gaps) == 5 * len(times) and max(gaps) < TOLERANCE

        # the apex, as a user sees it
        apex = float(np.mean(page.eval("() => window.azeecView.score().blocks[0].apex")))
        page.eval("(t) => window.azeecView.seek(t)", apex)
        page.eval("() => window.azeecView.frame()")
        page.screenshot(SHOTS / "big-threatening-apex.png")
        assert (SHOTS / "big-threatening-apex.png").stat().st_size > 20_000


def test_play_pause_speed_and_loop(tmp_path, page):
    (tmp_path / "u.azee").write_text("big-threatening(hot())\n")
    with served(tmp_path) as s:
        open_page(page, s.url, 1)
        for speed in ("0.25", "2"):
            page.eval("() => window.azeecView.seek(0)")
            page.select("#speed", speed)
            page.click("#play")
            assert page.eval("() => window.azeecView.playing()")
            # the playhead follows the wall clock times the speed, frame to frame (a pair of frames
            # more than a second apart, or across the loop, says nothing: measured again)
            rates = []
            for _ in range(40):    # a loaded machine drops frames: more tries, the same three measured
                first = page.wait("() => window.azeecView.clock().time > 0 && window.azeecView.clock()")
                later = page.wait("(n) => window.azeecView.clock().now > n && window.azeecView.clock()", first["now"])
                if later["now"] - first["now"] < 900 and later["time"] > first["time"]:
                    rates.append((later["time"] - first["time"]) / ((later["now"] - first["now"]) / 1000))
                if len(rates) == 3:
                    break
            page.click("#play")       # pause
            assert len(rates) == 3 and rates == pytest.approx([float(speed)] * 3, rel=1e-6), (speed, rates)
            held = page.eval("() => window.azeecView.time()")
            time.sleep(0.3)
            assert page.eval("() => window.azeecView.time()") == held
        # loop on: past the end it starts again; loop off: it stops at the end
        duration = page.eval("() => window.azeecView.duration()")
        page.eval("(t) => window.azeecView.seek(t)", duration - 0.1)
        page.press("Space")
        page.wait("(d) => window.azeecView.time() < d - 0.2", duration, timeout=10)
        page.press("Space")
        page.click("#loop")
        page.eval("(t) => window.azeecView.seek(t)", duration - 0.1)
        page.click("#play")
        page.wait("() => !window.azeecView.playing()", timeout=10)
        assert page.eval("() => window.azeecView.time()") == pytest.approx(duration)
        assert page.eval("() => document.getElementById('play').textContent") == "play"


def test_clicking_a_block_shows_its_rule_source_and_weights(tmp_path, page):
    src = tmp_path / "u.azee"
    src.write_text("# a comment line first\nbig-threatening(hot())\n")
    timeline = expected(src)
    with served(tmp_path) as s:
        open_page(page, s.url, 1)
        page.eval("() => window.azeecView.seek(1.2)")
        page.click(".block[data-label='GRIN.FACE']")
        panel = page.eval("""() => { const p = document.getElementById('panel');
            return { ref: p.dataset.ref, rule: p.querySelector('.rule').textContent, origin: p.querySelector('.origin').textContent,
                     defined: p.querySelector('.defined').textContent, quotes: [...p.querySelectorAll('pre')].map((q) => q.textContent),
                     rows: [...p.querySelectorAll('#weights tr[data-morph]')].map((r) => [...r.children].map((c) => c.textContent)) }; }""")
        score = page.eval("() => window.azeecView.score()")
        grin = score["blocks"][int(panel["ref"].split(":")[1])]
        assert grin["label"] == "GRIN.FACE" and panel["rule"] == "big-threatening"
        assert panel["origin"] == "u.azee:2:1"
        assert panel["quotes"][0] == "   2 | big-threatening(hot())\n     | ^"
        assert panel["defined"] == grin["defined_at"] and grin["defined_at"].startswith("templates/facial.azee:")
        assert grin["defined_line"] in panel["quotes"][1]
        assert [(r[0], float(r[1])) for r in panel["rows"]] == [(m["morph"], m["weight"]) for m in grin["morphs"]]
        assert [r[3] for r in panel["rows"]] == [m["at"] for m in grin["morphs"]]
        now = timeline.weights(1.2)
        assert len(panel["rows"]) == 8
        for morph, _, shown, _ in panel["rows"]:
            assert float(shown) == pytest.approx(now[morph], abs=1e-3)
        assert page.eval("() => document.querySelector('.block.selected').dataset.label") == "GRIN.FACE"
        # the sign, chosen from the keyboard: its gloss and its place in the source
        page.eval("() => document.querySelector('.block[data-rule=hot]').focus()")
        page.press("Enter")
        assert page.eval("() => document.querySelector('#panel .origin').textContent") == "u.azee:2:17"
        assert page.eval("() => document.querySelector('#panel .label').textContent").startswith("hot.SIG")


def test_live_reload_diagnostics_and_the_last_good_animation(tmp_path, page, monkeypatch):
    monkeypatch.chdir(tmp_path)          # file names as the server, run here, prints them
    src, lexicon = Path("u.azee"), Path("lex.toml")
    src.write_text("big-threatening(hot())\n")
    lexicon.write_text("[signs]\nhot = 0.8\n")
    options = Options(lexicons=(lexicon,))
    with served(tmp_path, "u.azee", "--lexicon", "lex.toml") as s:
        open_page(page, s.url, 1)
        page.eval("() => window.azeecView.seek(1.0)")

        # a save recompiles and reloads at the same playhead time
        src.write_text("with-worry(hot())\n")
        page.wait("() => window.azeecView.version() === 2", timeout=30)
        assert page.eval("() => window.azeecView.time()") == pytest.approx(1.0)
        assert page.eval("() => [...new Set([...document.querySelectorAll('.block.face')].map((b) => b.dataset.rule))]") == ["with-worry"]
        good = expected(src, options)
        count, moving, worst = compare_weights(page, good, [1.0, 0.8, 1.2])
        assert count > 0 and moving > 0 and worst < TOLERANCE

        # a broken save: the terminal's diagnostic in the page, the last good animation kept
        src.write_text("with-worry(hot(\n")
        page.wait("() => window.azeecView.build() === 3", timeout=30)
        sources = Sources()
        with pytest.raises(CompileError) as caught:
            compile_file(src, options, sources)
        terminal = [render(d, sources) for d in caught.value.diagnostics]
        shown = page.eval("() => [...document.querySelectorAll('#diagnostics pre.error')].map((p) => p.textContent)")
        assert shown == terminal and terminal[0].startswith("u.azee:1:16: error[E002]")
        assert "^" in terminal[0]
        assert page.eval("() => document.getElementById('status').className") == "status error"
        assert "keeps the last good animation (build 2)" in page.eval("() => document.getElementById('status').textContent")
        assert page.eval("() => window.azeecView.version()") == 2
        count, moving, worst = compare_weights(page, good, [1.0, 1.1])
        assert count > 0 and moving > 0 and worst < TOLERANCE
        page.eval("() => window.azeecView.frame()")
        page.screenshot(SHOTS / "broken-edit.png")

        # the fix reloads
        src.write_text("big-threatening(hot())\n")
        page.wait("() => window.azeecView.version() === 4", timeout=30)
        assert page.eval("() => document.getElementById('diagnostics').hidden")
        count, moving, worst = compare_weights(page, expected(src, options), [0.9, 1.2])
        assert count > 0 and moving > 0 and worst < TOLERANCE

        # so does a save of a file the input depends on: the lexicon
        lexicon.write_text("[signs]\nhot = 1.6\n")
        page.wait("() => window.azeecView.version() === 5", timeout=30)
        longer = expected(src, options)
        assert page.eval("() => window.azeecView.duration()") == pytest.approx(longer.duration)
        assert longer.duration > 2.5
        count, moving, worst = compare_weights(page, longer, [1.0, 1.8])
        assert count > 0 and moving > 0 and worst < TOLERANCE
        assert page.log()["errors"] == []
    assert "error[E002]" in s.stderr and "the page keeps the last good animation" in s.stderr
    assert "lex.toml changed: build 5" in s.stderr


def test_static_page_opens_from_file_with_no_server(tmp_path, page):
    src = tmp_path / "big-threatening.azee"
    src.write_text(EXAMPLE.read_text())
    out = tmp_path / "shared" / "big-threatening.html"
    out.parent.mkdir()          # azeec creates no folder (E304), as for every output
    proc = subprocess.run([sys.executable, "-m", "azeec", "view", src.name, "--static", str(out)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    html = out.read_bytes()
    assert len(html) < 4_000_000
    timeline = expected(src)
    page.goto(out.as_uri())
    page.wait(READY, timeout=30)
    count, moving, worst = compare_weights(page, timeline, list(np.round(np.linspace(0.05, 2.1, 30), 4)))
    assert count >= 30 * 94 and moving > 50 and worst < TOLERANCE
    page.click(".block[data-label='GRIN.FACE']")
    assert page.eval("() => document.querySelector('#panel .rule').textContent") == "big-threatening"
    assert page.eval("() => document.getElementById('status').textContent").startswith("static file")
    log = page.log()
    assert log["errors"] == []
    mine = log["requests"][log["requests"].index(out.as_uri()):]
    assert mine and all(u.startswith(("file:", "data:", "blob:")) for u in mine), mine
    page.eval("(t) => window.azeecView.seek(t)", 0.95)
    page.eval("() => window.azeecView.frame()")
    page.screenshot(SHOTS / "static-apex.png")
    # same input, same file
    again = tmp_path / "again.html"
    subprocess.run([sys.executable, "-m", "azeec", "view", src.name, "--static", str(again)], cwd=tmp_path,
                   check=True, capture_output=True, timeout=120)
    assert again.read_bytes() == html


@pytest.mark.parametrize("published, track, rule, constraint", [
    ("not-a-tree-but-a-wardrobe.azee", "head", "nicht-sondern", "trill(bone head)"),
])
def test_carried_head_and_gaze_constraints_sit_on_their_tracks(tmp_path, page, published, track, rule, constraint):
    """Head and gaze constraints the score carries without animating them: on the head or eyes
    track, marked as carried, and listed in the block panel."""
    out = tmp_path / "p.html"
    proc = subprocess.run([sys.executable, "-m", "azeec", "view", f"tests/published/{published}", "--static", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    page.goto(out.as_uri())
    page.wait(READY, timeout=30)
    carried = page.eval(f"""() => [...document.querySelectorAll('.lane[data-track={track}] .block')]
        .map((b) => [b.dataset.rule, b.classList.contains('carried'), b.dataset.ref])""")
    assert [c[:2] for c in carried] == [[rule, True]]
    page.click(f".block[data-ref='{carried[0][2]}']")
    rows = page.eval("() => [...document.querySelectorAll('#carried tr')].map((r) => [...r.children].map((c) => c.textContent))")
    score = page.eval("() => window.azeecView.score()")
    block = score["blocks"][int(carried[0][2].split(":")[1])]
    assert rows == [[constraint, block["manual"][0]["at"]]]
    assert "not animated" in page.eval("() => document.querySelector('#panel .label').textContent")
    assert page.log()["errors"] == []


def test_an_animated_gaze_sits_on_the_eyes_track(tmp_path, page):
    """about-ref's look-at turns the eyes and the head (issue 15): animated, on the eyes track."""
    out = tmp_path / "p.html"
    proc = subprocess.run([sys.executable, "-m", "azeec", "view", "tests/published/about-ref-irak.azee", "--static",
                           str(out)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    page.goto(out.as_uri())
    page.wait(READY, timeout=30)
    eyes = page.eval("""() => [...document.querySelectorAll('.lane[data-track=eyes] .block')]
        .map((b) => [b.dataset.rule, b.classList.contains('carried')])""")
    assert eyes == [["about-ref", False]]
    assert page.log()["errors"] == []


def test_head_and_eyes_get_their_own_tracks(tmp_path, page):
    """Blocks that move only the head or only the eyes (FACS 51-58, 61-64) go on their own tracks."""
    from azeec.view.page import static_html
    from azeec.view.session import Session

    src = tmp_path / "u.azee"
    src.write_text("big-threatening(hot())\n")
    session = Session(src, Options())
    assert session.build().ok
    state = session.state()
    score = state["good"]["score"]
    menace = score["blocks"][0]
    score["blocks"] += [
        {**menace, "label": "NOD.HEAD", "rule": "nod", "morphs": [{**menace["morphs"][0], "morph": "AU53", "region": "head"}]},
        {**menace, "label": "LOOK.EYES", "rule": "look", "morphs": [{**menace["morphs"][0], "morph": "AU61"}]},
        {**menace, "label": "MIXED", "rule": "mixed", "morphs": [{**menace["morphs"][0], "morph": "AU62"}, menace["morphs"][0]]},
    ]
    out = tmp_path / "tracks.html"
    out.write_bytes(static_html(state, session.good.glb))
    page.goto(out.as_uri())
    page.wait(READY, timeout=30)
    tracks = page.eval("""() => Object.fromEntries([...document.querySelectorAll('.lane.first')].map((l) =>
        [l.dataset.track, [...document.querySelectorAll(`.lane[data-track=${l.dataset.track}] .block`)].map((b) => b.dataset.label)]))""")
    assert tracks["head"] == ["NOD.HEAD"] and tracks["eyes"] == ["LOOK.EYES"]
    assert "MIXED" in tracks["face"] and "MENACE.FACE" in tracks["face"]


def test_an_avatar_of_ones_own_with_textures_loads_and_its_warnings_show(tmp_path, page):
    avatar = (ROOT / "tests" / "avatars" / "blender-facs-arkit.glb").resolve()
    src = tmp_path / "u.azee"
    src.write_text("big-threatening(hot())\n")
    sources = Sources()
    result = compile_file(src, Options(avatar=avatar), sources)
    terminal = [render(d, sources).replace(str(src), "u.azee") for d in result.diagnostics]
    assert len(terminal) >= 1 and all("warning[W301]" in t for t in terminal)
    with served(tmp_path, "u.azee", "--avatar", str(avatar)) as s:
        open_page(page, s.url, 1)
        assert page.log()["errors"] == []        # its embedded texture loads under the page's policy
        shown = page.eval("() => [...document.querySelectorAll('#diagnostics pre.warning')].map((p) => p.textContent)")
        assert shown == terminal
        assert page.eval("() => document.querySelector('#diagnostics summary').textContent") == f"{len(terminal)} warnings"
        assert page.eval("() => document.getElementById('status').className") == "status warning"
        meshes = page.eval("() => window.azeecView.influences()")
        assert meshes and all(m["influences"] for m in meshes)
    for text in terminal:
        assert text in s.stderr


def test_linear_keys_play_and_plot_the_scheduled_curves_at_their_frames(tmp_path, page):
    """With --sample the file holds LINEAR keys: the page plays and plots them as they are."""
    src = tmp_path / "u.azee"
    src.write_text("big-threatening(hot())\nwith-worry(takes-a-while(hot()))\n")
    out = tmp_path / "u.html"
    proc = subprocess.run([sys.executable, "-m", "azeec", "view", "u.azee", "--sample", "30", "--static", "u.html"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    timeline = expected(src, Options(sample_fps=30))
    page.goto(out.as_uri())
    page.wait(READY, timeout=30)
    assert page.eval("() => window.azeecView.score().interpolation") == "LINEAR"
    frames = [k / 30 for k in range(1, int(timeline.duration * 30), 4)]
    count, moving, worst = compare_weights(page, timeline, frames)
    assert count >= len(frames) * 94 and moving > 50 and worst < TOLERANCE
    morphs = list(page.eval("() => Object.keys(window.azeecView.score().morphs)"))
    gaps = [abs(page.eval(f"(t) => window.azeecView.curve('{m}', t)", t) - timeline.weights(t)[m])
            for m in morphs for t in frames[::3]]
    assert len(gaps) > 100 and max(gaps) < TOLERANCE
