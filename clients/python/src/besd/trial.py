"""A trial handed out by ``Study.suggest()``: run θ for budget τ, then report, fail or abandon.

Used as a context manager it keeps its lease alive from a background thread while the block
runs, fails the trial (with the exception as the reason) when the block raises, and abandons
it when the block is interrupted (KeyboardInterrupt, SystemExit) or ends without a report.
"""

from __future__ import annotations

import logging
import math
import threading
from types import TracebackType
from typing import TYPE_CHECKING, Callable

from .errors import BesdError
from .records import Params
from .transport import RetryPolicy, Transport

if TYPE_CHECKING:
    from .study import Study

log = logging.getLogger("besd")

# The server keeps at most this much of a failure's reason.
REASON_LIMIT = 2000


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value}")
    return value


class Trial:
    def __init__(
        self,
        study: Study,
        trial: int,
        theta: tuple[float, ...],
        tau: int,
        params: Params,
        phase: str,
        lease_expires_at: str,
        lease_seconds: int,
    ) -> None:
        self.study = study
        self.trial = trial
        self.theta = theta
        self.tau = tau
        self.params = params
        self.phase = phase
        self.lease_expires_at = lease_expires_at
        self.lease_seconds = lease_seconds
        self._finished = threading.Event()
        self._heartbeat: _Heartbeat | None = None

    def __repr__(self) -> str:
        return f"Trial({self.trial}, params={self.params}, tau={self.tau}, phase={self.phase!r})"

    @property
    def finished(self) -> bool:
        """True once the trial was reported at its budget, failed or abandoned here."""
        return self._finished.is_set()

    @property
    def _transport(self) -> Transport:
        return self.study.transport

    def report(self, y: float, y_var: float | None = None) -> None:
        """The score at the trial's budget τ (``y_var``: its within-run variance, if known).
        Retried under one Idempotency-Key; the server also takes an identical repeat as a no-op."""
        self._observe(self.tau, y, y_var)

    def checkpoint(self, tau: int, y: float, y_var: float | None = None) -> None:
        """The score at a smaller budget the run has just passed (a study budget ≤ τ), posted
        now so that it counts even if the run dies later."""
        self._observe(int(tau), y, y_var)

    def _observe(self, tau: int, y: float, y_var: float | None) -> None:
        body: dict[str, object] = {
            "study": self.study.name,
            "trial": self.trial,
            "tau": tau,
            "y": _finite("y", y),
        }
        if y_var is not None:
            body["y_var"] = _finite("y_var", y_var)
        self._transport.post("/observe", body, keyed=True)
        if tau == self.tau:
            self._finished.set()

    def fail(self, reason: str | None = None) -> None:
        """The run failed: the trial stops steering the model and is not handed out again."""
        body: dict[str, object] | None = None if reason is None else {"reason": reason[:REASON_LIMIT]}
        self._end("fail", "failed", body)

    def abandon(self) -> None:
        """Give the trial back without a result (a late result is still accepted)."""
        self._end("abandon", "abandoned", None)

    def heartbeat(self) -> None:
        """Extend the lease by its length."""
        self._transport.post(f"/trials/{self.trial}/heartbeat")

    def _end(self, action: str, state: str, body: dict[str, object] | None) -> None:
        try:
            self._transport.post(f"/trials/{self.trial}/{action}", body)
        except BesdError as e:
            # These routes take no Idempotency-Key: when a retry finds the trial finished, an
            # earlier try may have been the one that finished it.
            if not (
                e.code == "trial_finished"
                and e.attempts > 1
                and self.study.trial_record(self.trial).state == state
            ):
                raise
        self._finished.set()

    def __enter__(self) -> Trial:
        self._heartbeat = _Heartbeat(self._transport, self.trial, interval=max(self.lease_seconds / 3, 0.2))
        self._heartbeat.start()
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if self._heartbeat is not None:
            self._heartbeat.stop()
            self._heartbeat = None
        if self.finished:
            return
        if isinstance(error, Exception):
            self._quietly(lambda: self.fail(f"{type(error).__name__}: {error}"))
        else:
            if error is None:
                log.warning("trial %d ended without a report: abandoning it", self.trial)
            self._quietly(self.abandon)

    def _quietly(self, end: Callable[[], None]) -> None:
        """Ends the trial on the way out of a block without hiding the block's own exception."""
        try:
            end()
        except BesdError as e:
            log.warning("trial %d: could not end it: %s", self.trial, e)


class _Heartbeat:
    """A daemon thread that extends a lease every ``interval`` seconds until stopped, or until
    the server says the lease is gone (the trial finished or expired)."""

    def __init__(self, transport: Transport, trial: int, interval: float) -> None:
        # One try per beat, bounded by the beat: the next beat is the retry, and stop() never
        # waits out a long backoff.
        self._transport = Transport(
            transport.base, transport.token, RetryPolicy(attempts=1), min(transport.timeout, interval)
        )
        self._trial = trial
        self._interval = interval
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"besd-heartbeat-{trial}", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        while not self._stop.wait(self._interval):
            try:
                self._transport.post(f"/trials/{self._trial}/heartbeat")
            except BesdError as e:
                if e.status in (404, 409):
                    log.warning("trial %d: heartbeat stopped: %s", self._trial, e.message)
                    return
                log.warning("trial %d: heartbeat failed, retrying at the next beat: %s", self._trial, e)
