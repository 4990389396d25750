"""The WebSocket server: one warm head (worker.HeadWorker), one Session per connection, and the
viewer page with its files, all on one port.

HTTP (GET only, a fixed table of paths; nothing a client sends names a file):
    /            the viewer page          /viewer.js   its script
    /mesh.bin    the head with its morph targets (viewer_mesh.py)
    /healthz     "ok" and the session count (for a load balancer)
    /stats       JSON: sessions, sentences made, seconds the worker was busy
    /ws          the WebSocket (protocol.py, docs/protocol.md)
With a token, /ws and /mesh.bin need it (`?token=T`, or the header `Authorization: Bearer T`);
the page and its script are public (the page passes its own ?token= on).
A WebSocket whose Origin header names another host than the one it connected to is refused
(a page of another site may not drive the head).
"""

from __future__ import annotations

import asyncio
import hmac
import http
import ipaddress
import json
import logging
import socket
from dataclasses import dataclass
from importlib import resources
from urllib.parse import parse_qs, urlsplit

from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.datastructures import Headers
from websockets.http11 import Request, Response

from ..errors import InputError
from ..face.head.asset import load_head_asset
from ..face.head.retarget import Retargeter
from ..head import DEFAULT_FPS, TalkingHead
from ..motion.life_generator import LifeOptions
from . import protocol as P
from .session import Limits, Session
from .viewer_mesh import build_viewer_mesh
from .worker import HeadWorker

log = logging.getLogger("thinkhead_native.serve")

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
MAX_SESSIONS = 64
# websockets closes a connection whose message exceeds this; below it, protocol.py answers
# oversized messages with an error and the connection goes on.
WS_MAX_SIZE = 4 * P.MAX_MESSAGE_BYTES
# The kernel's send buffer of a session's socket, fixed: Linux would otherwise grow it to
# megabytes (tcp_wmem) for a client that reads nothing, tens of seconds of speech made for nobody.
# 128 KiB is about 3 s of the stream, and 640 KB/s at a 200 ms round trip (a stream needs ~50).
SEND_BUFFER_BYTES = 128 * 1024
STATIC = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/index.html": ("index.html", "text/html; charset=utf-8"),
    "/viewer.js": ("viewer.js", "text/javascript; charset=utf-8"),
}


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_bind(host: str, token: str | None) -> None:
    """Loopback needs no token; any other address does (the server speaks to the network)."""
    if not is_loopback(host) and not token:
        raise InputError(f"--host {host} is not a loopback address: give --token (clients must send it)")
    if token is not None and (len(token) < 8 or not token.isprintable()):
        raise InputError("--token must be at least 8 printable characters")


@dataclass
class ServerConfig:
    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT
    token: str | None = None
    fps: float = DEFAULT_FPS
    max_sessions: int = MAX_SESSIONS
    limits: Limits | None = None
    voice: str = "kal"
    life: LifeOptions | None = None  # the warm head's blinks, gaze and head motion (None: all on)


def _response(status: http.HTTPStatus, body: bytes, content_type: str) -> Response:
    headers = Headers(
        [
            ("Content-Type", content_type),
            ("Content-Length", str(len(body))),
            ("Cache-Control", "no-store"),
            ("X-Content-Type-Options", "nosniff"),
            ("Connection", "close"),
        ]
    )
    return Response(status.value, status.phrase, headers, body)


class HeadServer:
    """`await HeadServer(config).start()`, then `await server.serve_forever()` or `close()`."""

    def __init__(self, config: ServerConfig, head: TalkingHead | None = None):
        check_bind(config.host, config.token)
        self.config = config
        self._head = head
        self.sessions: set[Session] = set()
        self.worker: HeadWorker | None = None
        self._files: dict[str, bytes] = {}
        self._server: Server | None = None
        self.port = config.port

    async def start(self) -> HeadServer:
        head = self._head or TalkingHead(voice=self.config.voice, life=self.config.life)
        self.worker = HeadWorker(head)

        def warm():
            asset = load_head_asset()
            mesh = build_viewer_mesh(asset, head.db, Retargeter(asset))
            _ = head.tts  # start Festival now, not on the first sentence
            return mesh

        self._files["/mesh.bin"] = await self.worker.run(warm)
        static = resources.files("thinkhead_native.serve") / "static"
        for name, _ in STATIC.values():
            self._files[name] = (static / name).read_bytes()
        self._server = await serve(
            self._handler,
            self.config.host,
            self.config.port,
            process_request=self._process_request,
            max_size=WS_MAX_SIZE,
            max_queue=16,
            write_limit=64 * 1024,
            compression=None,
            server_header="thinkhead-native",
        )
        self.port = self._server.sockets[0].getsockname()[1]
        return self

    # -- HTTP and the handshake
    def _authorised(self, request: Request) -> bool:
        token = self.config.token
        if not token:
            return True
        query = parse_qs(urlsplit(request.path).query)
        given = query.get("token", [""])[0]
        auth = request.headers.get("Authorization", "")
        if auth.startswith("Bearer "):
            given = auth[len("Bearer ") :]
        return hmac.compare_digest(given.encode(), token.encode())

    def _process_request(self, connection: ServerConnection, request: Request) -> Response | None:
        path = urlsplit(request.path).path
        if path in ("/ws", "/mesh.bin") and not self._authorised(request):
            return _response(http.HTTPStatus.UNAUTHORIZED, b"token required\n", "text/plain")
        upgrade = request.headers.get("Upgrade", "").lower() == "websocket"
        if path == "/ws" and upgrade:
            origin = request.headers.get("Origin")
            if origin is not None and urlsplit(origin).netloc != request.headers.get("Host", ""):
                return _response(http.HTTPStatus.FORBIDDEN, b"cross-origin WebSocket refused\n", "text/plain")
            if len(self.sessions) >= self.config.max_sessions:
                return _response(http.HTTPStatus.SERVICE_UNAVAILABLE, b"too many sessions\n", "text/plain")
            return None
        if path == "/healthz":
            return _response(http.HTTPStatus.OK, f"ok {len(self.sessions)}\n".encode(), "text/plain")
        if path == "/stats":
            return _response(http.HTTPStatus.OK, json.dumps(self.stats()).encode(), "application/json")
        if path == "/mesh.bin":
            return _response(http.HTTPStatus.OK, self._files["/mesh.bin"], "application/octet-stream")
        if path in STATIC:
            name, kind = STATIC[path]
            return _response(http.HTTPStatus.OK, self._files[name], kind)
        return _response(http.HTTPStatus.NOT_FOUND, b"not found\n", "text/plain")

    async def _handler(self, ws: ServerConnection) -> None:
        assert self.worker is not None
        sock = ws.transport.get_extra_info("socket")
        if sock is not None:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER_BYTES)
        session = Session(ws, self.worker, self.config.fps, self.config.limits)
        self.sessions.add(session)
        log.info("%s: connected from %s", session.id, ws.remote_address)
        try:
            await session.run()
        except Exception as exc:  # one session's failure never reaches the others
            log.info("%s: closed (%s)", session.id, type(exc).__name__)
        finally:
            self.sessions.discard(session)

    def stats(self) -> dict:
        w = self.worker
        return {
            "sessions": len(self.sessions),
            "sentences": 0 if w is None else w.sentences_made,
            "worker_busy_s": 0.0 if w is None else round(w.busy_seconds, 4),
        }

    async def serve_forever(self) -> None:
        assert self._server is not None
        await self._server.serve_forever()

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
            await self._server.wait_closed()
        if self.worker is not None:
            await asyncio.get_running_loop().run_in_executor(None, self.worker.close)
