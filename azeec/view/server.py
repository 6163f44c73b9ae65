"""The page's server: it listens on 127.0.0.1 only, answers only requests addressed to
localhost (a web page elsewhere cannot reach it through DNS rebinding), serves a fixed
list of paths (the page's own files and the compiled result, never a file named by the
request), and tells the page through Server-Sent Events when the input was rebuilt."""
from __future__ import annotations

import errno
import socket
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs

from azeec.view.page import Asset, served_assets
from azeec.view.session import Session
from azeec.view.watch import Watcher

HOST = "127.0.0.1"
DEFAULT_PORT = 8130
POLL_SECONDS = 0.25      # how often the watcher looks at the input's files
KEEPALIVE_SECONDS = 15   # an idle event stream sends a comment this often
SUGGEST_WITHIN = 100     # ports looked at after a taken one

HEADERS = {
    "Cache-Control": "no-store",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cross-Origin-Resource-Policy": "same-origin",
    "X-Frame-Options": "DENY",
}


class PortError(Exception):
    """The port cannot be listened on; `free` is the next port that can, if any."""

    def __init__(self, port: int, reason: str, free: int | None):
        super().__init__(reason)
        self.port, self.reason, self.free = port, reason, free


def free_port_after(port: int) -> int | None:
    for candidate in range(port + 1, min(port + 1 + SUGGEST_WITHIN, 65536)):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind((HOST, candidate))
            except OSError:
                continue
            return candidate
    return None


class ViewServer(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, session: Session, port: int = DEFAULT_PORT, assets: dict[str, Asset] | None = None):
        self.session = session
        self.assets = assets if assets is not None else served_assets()
        self.closing = threading.Event()
        self._watching: threading.Thread | None = None
        try:
            super().__init__((HOST, port), Handler)
        except OSError as exc:
            free = free_port_after(port) if exc.errno == errno.EADDRINUSE and port else None
            raise PortError(port, exc.strerror or str(exc), free) from None

    @property
    def port(self) -> int:
        return self.server_address[1]

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.port}/"

    def allowed_hosts(self) -> set[str]:
        hosts = {f"{HOST}:{self.port}", f"localhost:{self.port}"}
        return hosts | ({HOST, "localhost"} if self.port == 80 else set())

    def watch(self, watcher: Watcher, on_attempt=lambda attempt, changed: None, interval: float = POLL_SECONDS):
        """Rebuild when a file the input depends on is saved, until close(). The watcher's
        stamps are from before the first build, so a save during it is not missed."""
        def loop():
            while not self.closing.wait(interval):
                changed = watcher.changed()
                if not changed:
                    continue
                attempt = self.session.build()
                watcher.track(self.session.dependencies())
                on_attempt(attempt, changed)

        self._watching = threading.Thread(target=loop, name="azeec-view-watch", daemon=True)
        self._watching.start()

    def close(self) -> None:
        """Stop watching, end the event streams, stop listening."""
        self.closing.set()
        self.session.wake()
        self.server_close()
        if self._watching is not None:
            self._watching.join(5)


class Handler(BaseHTTPRequestHandler):
    server: ViewServer
    server_version = "azeec-view"
    sys_version = ""

    def version_string(self) -> str:
        return self.server_version

    def log_message(self, format, *args):   # the terminal shows builds, not requests
        pass

    def do_GET(self):
        self._answer(body=True)

    def do_HEAD(self):
        self._answer(body=False)

    def _answer(self, body: bool) -> None:
        hosts = self.headers.get_all("Host") or []
        if len(hosts) != 1 or hosts[0].strip().lower() not in self.server.allowed_hosts():
            self._send(403, b"azeec view answers only to requests for " + self.server.url.encode() + b"\n",
                       "text/plain; charset=utf-8", body=body)
            return
        # The path is looked up as sent: no decoding, no joining, so nothing names a file.
        target = self.path
        if not target.startswith("/") or target.startswith("//"):
            self._send(400, b"bad request target\n", "text/plain; charset=utf-8", body=body)
            return
        path, _, query = target.partition("?")
        session = self.server.session
        if path == "/api/events" and body:
            self._events()
        elif path == "/api/build":
            self._send(200, session.state_json(), "application/json", body=body)
        elif path == "/api/result.glb":
            good = session.good
            asked = parse_qs(query).get("v", [None])[0]
            if good is None:
                self._send(404, b"no good build yet\n", "text/plain; charset=utf-8", body=body)
            elif asked is not None and asked != str(good.version):
                self._send(409, b"that build is no longer the one shown\n", "text/plain; charset=utf-8", body=body)
            else:
                self._send(200, good.glb, "model/gltf-binary", body=body, extra={"X-Azeec-Version": str(good.version)})
        elif (asset := self.server.assets.get(path)) is not None:
            extra = {"Content-Security-Policy": asset.csp} if asset.csp else {}
            self._send(200, asset.data, asset.content_type, body=body, extra=extra)
        else:
            self._send(404, b"not found\n", "text/plain; charset=utf-8", body=body)

    def _send(self, status: int, data: bytes, content_type: str, body: bool = True, extra: dict | None = None):
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(data)))
        for name, value in {**HEADERS, **(extra or {})}.items():
            self.send_header(name, value)
        self.end_headers()
        if body:
            self.wfile.write(data)

    def _events(self) -> None:
        """`event: build` with the attempt's version on connect and after every rebuild."""
        self.send_response(200)
        self.send_header("Content-Type", "text/event-stream")
        for name, value in HEADERS.items():
            self.send_header(name, value)
        self.end_headers()
        session, closing = self.server.session, self.server.closing
        seen = 0
        try:
            self.wfile.write(b"retry: 1000\n\n")
            while not closing.is_set():
                version = session.wait(seen, KEEPALIVE_SECONDS, stop=closing.is_set)
                if closing.is_set():
                    break
                if version > seen:
                    self.wfile.write(f"event: build\ndata: {version}\n\n".encode())
                    seen = version
                else:
                    self.wfile.write(b": keepalive\n\n")
        except OSError:     # the page went away
            pass
        self.close_connection = True
