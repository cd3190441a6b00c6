"""The one exception the client raises for anything the server or the network refused."""

from __future__ import annotations


class BesdError(Exception):
    """A request that failed for good.

    ``code`` and ``message`` are the server's ``{"error": {"code", "message"}}``; ``status`` is
    the HTTP status. When the server could not be reached at all (every retry failed),
    ``status`` is None and ``code`` is ``"unreachable"``. ``attempts`` counts the tries, so a
    caller can tell an answer to a retry (where an earlier try may have landed) from a first one.
    """

    def __init__(
        self,
        code: str,
        message: str,
        *,
        status: int | None = None,
        method: str = "",
        path: str = "",
        attempts: int = 1,
    ) -> None:
        super().__init__(f"{method} {path}: {status if status is not None else '-'} {code}: {message}")
        self.code = code
        self.message = message
        self.status = status
        self.method = method
        self.path = path
        self.attempts = attempts
