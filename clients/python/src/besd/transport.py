"""JSON over HTTP with the retries a lab network needs.

Connection errors, timeouts, 5xx answers and "idempotency key still in flight" conflicts are
retried with exponential backoff and jitter; every retry of a POST carries the same
Idempotency-Key, so the server applies a retried ``/observe`` or ``/suggest`` once.
"""

from __future__ import annotations

import http.client
import json
import random
import secrets
import time
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .errors import BesdError


@dataclass(frozen=True)
class RetryPolicy:
    """How often and how patiently to retry: ``attempts`` in all, the first included; the pause
    before retry i is drawn from [d/2, d] with d = min(max_delay, base_delay * 2**i), so
    workers that failed together do not come back together. The default rides out about two
    minutes of a restarting server."""

    attempts: int = 12
    base_delay: float = 0.25
    max_delay: float = 20.0

    def delay(self, retry: int) -> float:
        d = min(self.max_delay, self.base_delay * 2.0 ** min(retry, 20))
        return d / 2 + random.uniform(0, d / 2)


def idempotency_key() -> str:
    """A fresh random key (128 bits, hex)."""
    return secrets.token_hex(16)


class Transport:
    """Requests to one server, with its token; safe to share between threads (each request
    opens its own connection)."""

    def __init__(
        self,
        url: str,
        token: str | None,
        retry: RetryPolicy,
        timeout: float,
    ) -> None:
        parsed = urllib.parse.urlsplit(url)
        if parsed.scheme not in ("http", "https") or not parsed.netloc:
            raise ValueError(f"the server URL {url!r} is not an http(s):// URL")
        self.base = url.rstrip("/")
        self.token = token
        self.retry = retry
        self.timeout = timeout

    def get(self, path: str, query: Mapping[str, object] | None = None) -> Any:
        if query:
            path = f"{path}?{urllib.parse.urlencode({k: v for k, v in query.items() if v is not None})}"
        return self.send("GET", path)

    def post(self, path: str, body: Mapping[str, object] | None = None, *, keyed: bool = False) -> Any:
        """A POST; with ``keyed`` its retries share one Idempotency-Key (the routes that take one:
        /observe, /suggest, /studies, /trials)."""
        return self.send("POST", path, body, idempotency_key() if keyed else None)

    def delete(self, path: str) -> Any:
        return self.send("DELETE", path)

    def send(
        self,
        method: str,
        path: str,
        body: Mapping[str, object] | None = None,
        key: str | None = None,
    ) -> Any:
        data = None if body is None else json.dumps(body, allow_nan=False).encode()
        headers = {"Accept": "application/json"}
        if data is not None:
            headers["Content-Type"] = "application/json"
        if key is not None:
            headers["Idempotency-Key"] = key
        if self.token is not None:
            headers["Authorization"] = f"Bearer {self.token}"
        last = ""
        for attempt in range(self.retry.attempts):
            if attempt > 0:
                time.sleep(self.retry.delay(attempt - 1))
            request = urllib.request.Request(self.base + path, data=data, headers=headers, method=method)
            try:
                with urllib.request.urlopen(request, timeout=self.timeout) as response:
                    raw = response.read()
            except urllib.error.HTTPError as answer:
                status = answer.code
                try:
                    text = answer.read()
                except (OSError, http.client.HTTPException) as e:
                    last = f"{status}, then the answer broke off: {e}"
                    continue
                code, message = _error_body(text)
                if status >= 500 or (status == 409 and code == "idempotency_in_flight"):
                    last = f"{status} {code}: {message}"
                    continue
                raise BesdError(
                    code, message, status=status, method=method, path=path, attempts=attempt + 1
                ) from None
            except (OSError, http.client.HTTPException) as e:
                # URLError (refused, unresolvable), resets, timeouts, a connection closed mid-answer.
                last = f"{type(e).__name__}: {e}"
                continue
            try:
                return json.loads(raw) if raw.strip() else None
            except ValueError as e:
                raise BesdError(
                    "bad_answer", f"the answer is not JSON: {e}", method=method, path=path
                ) from None
        raise BesdError(
            "unreachable",
            f"gave up after {self.retry.attempts} attempts: {last}",
            method=method,
            path=path,
            attempts=self.retry.attempts,
        )


def _error_body(raw: bytes) -> tuple[str, str]:
    """The server's ``{"error": {"code", "message"}}``, or the raw text of anything else."""
    text = raw.decode("utf-8", "replace")
    try:
        error = json.loads(text)["error"]
        code, message = error["code"], error["message"]
        if isinstance(code, str) and isinstance(message, str):
            return code, message
    except (ValueError, KeyError, TypeError):
        pass
    return "unexpected", text[:500]
