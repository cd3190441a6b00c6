"""A proxy in front of the real server that breaks chosen requests the way a network or a
restarting server does, and records every request it saw (method, path, Idempotency-Key).

Faults are consumed in order by the requests whose path starts with their prefix:
``"lose"`` forwards the request and drops the answer (the server acted, the client never hears),
``"503"`` answers 503 without forwarding, ``"reset"`` closes the connection unanswered.
"""

from __future__ import annotations

import socket
import socketserver
import threading
from typing import Optional

Seen = tuple[str, str, Optional[str], str]


def _read_request(sock: socket.socket) -> bytes | None:
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = sock.recv(65536)
        if not chunk:
            return None
        data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    length = 0
    for line in head.split(b"\r\n")[1:]:
        name, _, value = line.partition(b":")
        if name.strip().lower() == b"content-length":
            length = int(value.strip())
    while len(body) < length:
        chunk = sock.recv(65536)
        if not chunk:
            return None
        body += chunk
    return head + b"\r\n\r\n" + body


def _header(request: bytes, name: str) -> str | None:
    head = request.split(b"\r\n\r\n", 1)[0].decode("latin-1")
    for line in head.split("\r\n")[1:]:
        key, _, value = line.partition(":")
        if key.strip().lower() == name.lower():
            return value.strip()
    return None


class FaultyProxy:
    def __init__(self, upstream: str, faults: dict[str, list[str]]) -> None:
        host, port = upstream.rsplit(":", 1)
        self.upstream = (host, int(port))
        self.faults = {prefix: list(actions) for prefix, actions in faults.items()}
        self.seen: list[Seen] = []
        self._lock = threading.Lock()
        proxy = self

        class Handler(socketserver.BaseRequestHandler):
            def handle(self) -> None:
                proxy._handle(self.request)

        self._server = socketserver.ThreadingTCPServer(("127.0.0.1", 0), Handler)
        self._server.daemon_threads = True
        self.url = f"http://127.0.0.1:{self._server.server_address[1]}"
        threading.Thread(target=self._server.serve_forever, daemon=True).start()

    def _fault(self, path: str) -> str:
        with self._lock:
            for prefix, actions in self.faults.items():
                if path.startswith(prefix) and actions:
                    return actions.pop(0)
        return "pass"

    def _handle(self, client: socket.socket) -> None:
        request = _read_request(client)
        if request is None:
            return
        method, path = request.split(b" ", 2)[:2]
        action = self._fault(path.decode())
        with self._lock:
            self.seen.append((method.decode(), path.decode(), _header(request, "Idempotency-Key"), action))
        if action == "reset":
            return
        if action == "503":
            client.sendall(
                b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: 7\r\nConnection: close\r\n\r\nrestart"
            )
            return
        with socket.create_connection(self.upstream) as upstream:
            upstream.sendall(request)
            answer = b""
            while True:
                chunk = upstream.recv(65536)
                if not chunk:
                    break
                answer += chunk
        if action == "pass":
            client.sendall(answer)

    def requests(self, prefix: str) -> list[Seen]:
        with self._lock:
            return [s for s in self.seen if s[1].startswith(prefix)]

    def close(self) -> None:
        self._server.shutdown()
        self._server.server_close()
