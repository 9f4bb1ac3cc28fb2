"""The live map's HTTP server: the page, the map's layers and a server-sent-events stream of snapshots.

:class:`LiveMap` listens on 127.0.0.1 only (there is no host to choose: the page shows where a fleet
is, and answers anyone who can reach it) and answers only requests whose ``Host`` names the loopback
address or ``localhost`` at its port, so that a page elsewhere cannot read it through a DNS name
rebound to 127.0.0.1. It serves, on the standard library's :class:`~http.server.ThreadingHTTPServer`:

* ``/``: the page, and ``/static/...``: its script, style and Leaflet (package data, ``static/``);
* ``/airspace.geojson``: the layer given once (:func:`zsp.live.layers.airspace_layer`);
* ``/reservations.geojson``: the layer ``reservations()`` returns now (drones are added as they start);
* ``/events``: ``text/event-stream``: first a ``trails`` event (every drone's trail so far, for a page
  opened late) and the last snapshot, then a ``snapshot`` event per :meth:`LiveMap.publish`, in order.

:meth:`LiveMap.close` ends every stream and open connection, stops the server, closes its socket and
joins its threads: the port is free again once it returns.
"""

from __future__ import annotations

import json
import queue
import socket
import threading
from collections import deque
from collections.abc import Callable
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources

from zsp.errors import AppInputError

__all__ = ["LiveMap", "HOST"]

#: The only address the map listens on.
HOST = "127.0.0.1"
#: Points kept of each drone's trail (one a second: half an hour).
TRAIL_POINTS = 1800
#: Snapshots a stream may fall behind by before it is dropped (its page reconnects and starts afresh).
BACKLOG = 30
#: s: a comment is sent on an idle stream this often, so that a page gone away is noticed.
KEEPALIVE_S = 5.0
#: s: how long a connection may stay silent while a request is read.
REQUEST_TIMEOUT_S = 10.0

_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
          ".css": "text/css; charset=utf-8", ".json": "application/json", ".geojson": "application/geo+json",
          "LICENSE": "text/plain; charset=utf-8"}
#: Nothing is loaded from anywhere but this server (Leaflet builds its own inline styles and data images).
_POLICY = "default-src 'self'; img-src 'self' data:; style-src 'self' 'unsafe-inline'"


class LiveMap:
    """The live map's server (module docstring), on ``port`` (0: a free one) of 127.0.0.1.

    ``airspace`` is the static layer, ``reservations`` called per request for the reservations' layer;
    :meth:`publish` hands every open page a snapshot. A context manager: leaving it closes the map.
    """

    def __init__(self, airspace: dict, reservations: Callable[[], dict], *, port: int = 0) -> None:
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise AppInputError(f"--web {port!r}: a TCP port is 0 (a free one) to 65535")
        self._hub = _Hub()
        files = _static_files()
        files["/airspace.geojson"] = (_json(airspace), _TYPES[".geojson"])
        try:
            self._server = _Server((HOST, port), _handler(files, reservations, self._hub))
        except OSError as exc:
            raise AppInputError(f"--web {port}: cannot listen on {HOST}:{port}: {exc.strerror or exc}") from None
        self._thread = threading.Thread(target=self._server.serve_forever, name="zsp-live-map", daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        return self._server.server_address[1]

    @property
    def url(self) -> str:
        return f"http://{HOST}:{self.port}/"

    def publish(self, snapshot: dict) -> None:
        """Send ``snapshot`` (:meth:`gateway.watch.FleetWatch.snapshot`, JSON-ready) to every open page."""
        self._hub.publish(snapshot)

    def close(self) -> None:
        """End the streams, stop the server, close its socket, join its threads (module docstring)."""
        self._hub.close()
        self._server.shutdown()
        self._server.close_connections()
        self._server.server_close()             # joins the request threads
        self._thread.join()

    def __enter__(self) -> LiveMap:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


class _Hub:
    """The snapshots' fan-out: one queue per open stream, the last snapshot and each drone's trail."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._streams: set[queue.SimpleQueue] = set()
        self._trails: dict[str, deque] = {}
        self._last: str | None = None
        self._closed = False

    def publish(self, snapshot: dict) -> None:
        data = _json(snapshot).decode()
        with self._lock:
            for vehicle in snapshot["vehicles"]:
                p, trail = vehicle["position"], self._trails.setdefault(vehicle["drone"], deque(maxlen=TRAIL_POINTS))
                if p is not None and (not trail or trail[-1] != [p["lat"], p["lon"]]):
                    trail.append([p["lat"], p["lon"]])
            self._last = data
            for stream in list(self._streams):
                if stream.qsize() >= BACKLOG:    # a page that does not read: let it go
                    self._streams.discard(stream)
                    stream.put(None)
                else:
                    stream.put(data)

    def subscribe(self) -> tuple[queue.SimpleQueue, list[tuple[str, str]]]:
        """A new stream and what it starts with: the trails and the last snapshot."""
        stream = queue.SimpleQueue()
        with self._lock:
            if self._closed:
                stream.put(None)
            else:
                self._streams.add(stream)
            first = [("trails", _json({drone: list(trail) for drone, trail in self._trails.items()}).decode())]
            if self._last is not None:
                first.append(("snapshot", self._last))
        return stream, first

    def unsubscribe(self, stream: queue.SimpleQueue) -> None:
        with self._lock:
            self._streams.discard(stream)

    def close(self) -> None:
        with self._lock:
            self._closed = True
            for stream in self._streams:
                stream.put(None)
            self._streams.clear()


class _Server(ThreadingHTTPServer):
    """Request threads joined on close (not daemons), and every open connection known, to be shut."""

    daemon_threads = False

    def __init__(self, address, handler) -> None:
        self._open: set[socket.socket] = set()
        self._open_lock = threading.Lock()
        super().__init__(address, handler)

    def process_request(self, request, client_address) -> None:
        with self._open_lock:
            self._open.add(request)
        super().process_request(request, client_address)

    def shutdown_request(self, request) -> None:
        with self._open_lock:
            self._open.discard(request)
        super().shutdown_request(request)

    def close_connections(self) -> None:
        """Wake every request thread blocked on its connection: the connection is shut both ways."""
        with self._open_lock:
            for request in self._open:
                try:
                    request.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass                        # already closed by the page


def _handler(files: dict[str, tuple[bytes, str]], reservations: Callable[[], dict], hub: _Hub):
    """The request handler class of one map: its files, its reservations and its hub."""

    class Handler(BaseHTTPRequestHandler):
        timeout = REQUEST_TIMEOUT_S

        def do_GET(self) -> None:  # noqa: N802 - http.server's name
            host, port = self.server.server_address[:2]
            if self.headers.get("Host") not in (f"{host}:{port}", f"localhost:{port}"):
                self._send(HTTPStatus.FORBIDDEN, b"the live map answers only to its own address\n",
                           "text/plain; charset=utf-8")
                return
            path = self.path.split("?", 1)[0]
            if path == "/events":
                self._stream()
            elif path == "/reservations.geojson":
                self._send(HTTPStatus.OK, _json(reservations()), _TYPES[".geojson"])
            elif path in files:
                self._send(HTTPStatus.OK, *files[path])
            else:
                self._send(HTTPStatus.NOT_FOUND, b"not found\n", "text/plain; charset=utf-8")

        def _send(self, status: HTTPStatus, body: bytes, content_type: str) -> None:
            self.send_response(status)
            self._headers(content_type)
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def _headers(self, content_type: str) -> None:
            self.send_header("Content-Type", content_type)
            self.send_header("Cache-Control", "no-store")
            self.send_header("X-Content-Type-Options", "nosniff")
            self.send_header("Content-Security-Policy", _POLICY)

        def _stream(self) -> None:
            stream, first = hub.subscribe()
            try:
                self.send_response(HTTPStatus.OK)
                self._headers("text/event-stream")
                self.end_headers()
                self.wfile.write(b"retry: 1000\n\n")
                for event, data in first:
                    self._event(event, data)
                while True:
                    try:
                        data = stream.get(timeout=KEEPALIVE_S)
                    except queue.Empty:
                        self.wfile.write(b": keep-alive\n\n")
                        self.wfile.flush()
                        continue
                    if data is None:
                        break
                    self._event("snapshot", data)
            except OSError:
                pass                            # the page went away, or the map is closing
            finally:
                hub.unsubscribe(stream)

        def _event(self, event: str, data: str) -> None:
            self.wfile.write(f"event: {event}\ndata: {data}\n\n".encode())
            self.wfile.flush()

        def log_message(self, format: str, *args) -> None:  # noqa: A002 - http.server's signature
            """Quiet: the console belongs to the fleet's progress."""

    return Handler


def _static_files() -> dict[str, tuple[bytes, str]]:
    """The page and its files, by URL path: ``/`` is ``static/index.html``, the rest ``/static/...``."""
    root = resources.files(__package__).joinpath("static")
    files, folders = {}, [(root, "/static")]
    while folders:
        folder, url = folders.pop()
        for entry in folder.iterdir():
            if entry.is_dir():
                folders.append((entry, f"{url}/{entry.name}"))
            elif (kind := _TYPES.get(entry.name) or _TYPES.get("." + entry.name.rsplit(".", 1)[-1])) is not None:
                files[f"{url}/{entry.name}"] = (entry.read_bytes(), kind)
    files["/"] = files.pop("/static/index.html")
    return files


def _json(value) -> bytes:
    return json.dumps(value, allow_nan=False, separators=(",", ":")).encode()
