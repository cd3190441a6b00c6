"""The entry point: one server, one token, one worker name."""

from __future__ import annotations

import os
import secrets
import socket
import urllib.parse
from collections.abc import Mapping, Sequence

from .study import Study
from .transport import RetryPolicy, Transport

DEFAULT_SERVER = "http://127.0.0.1:8080"


class Client:
    """``url`` defaults to ``$BESD_SERVER``, then http://127.0.0.1:8080; ``token`` to
    ``$BESD_TOKEN`` (none when unset). ``worker`` names who runs the trials: a restarted script
    with the same name gets its live trials back first (default: host, pid and a random tag).
    ``timeout`` bounds one request in seconds (a suggestion may wait for a model fit)."""

    def __init__(
        self,
        url: str | None = None,
        *,
        token: str | None = None,
        worker: str | None = None,
        retry: RetryPolicy | None = None,
        timeout: float = 300.0,
    ) -> None:
        url = url or os.environ.get("BESD_SERVER") or DEFAULT_SERVER
        token = token if token is not None else os.environ.get("BESD_TOKEN") or None
        self.transport = Transport(url, token, retry or RetryPolicy(), timeout)
        self.worker = worker or f"{socket.gethostname()}-{os.getpid()}-{secrets.token_hex(4)}"

    def __repr__(self) -> str:
        return f"Client({self.transport.base!r}, worker={self.worker!r})"

    def create_study(
        self,
        name: str,
        space: Mapping[str, tuple[float, float]],
        budgets: Sequence[int],
        goal: str,
        *,
        costs: Sequence[float] | None = None,
        strategy: str | None = None,
        initial_design: int | str | None = None,
        seed: int | None = None,
        lease_seconds: int | None = None,
        checkpoints: bool | None = None,
    ) -> Study:
        """Creates the study, or opens it when one of that name has the same specification
        (so every copy of a script can run this line); another specification under the name
        raises BesdError ``study_exists``. ``space`` maps each parameter to its (low, high);
        ``initial_design`` is a number of points or ``"cost_aware"``, the server's default."""
        body: dict[str, object] = {
            "name": name,
            "space": [{"name": n, "low": float(lo), "high": float(hi)} for n, (lo, hi) in space.items()],
            "budgets": [int(b) for b in budgets],
            "goal": goal,
        }
        options = {
            "costs": None if costs is None else [float(c) for c in costs],
            "strategy": strategy,
            "initial_design": initial_design,
            "seed": seed,
            "lease_seconds": lease_seconds,
            "checkpoints": checkpoints,
        }
        body.update({k: v for k, v in options.items() if v is not None})
        view = self.transport.post("/studies", body, keyed=True)
        return Study(self.transport, self.worker, view)

    def study(self, name: str) -> Study:
        """Opens an existing study (BesdError ``study_not_found`` if there is none)."""
        view = self.transport.get(f"/studies/{urllib.parse.quote(name, safe='')}")
        return Study(self.transport, self.worker, view)
