"""A study on the server: suggestions, the history and the recommendation."""

from __future__ import annotations

import urllib.parse
from collections.abc import Mapping
from typing import Any

from .errors import BesdError
from .records import Observation, Recommendation, TrialRecord, params_of, theta_of
from .transport import Transport
from .trial import Trial

# Rows per request when reading a long history.
PAGE = 1000


class Study:
    """Made by ``Client.create_study`` or ``Client.study``; ``config`` is the server's view of
    the specification with every default filled in."""

    def __init__(self, transport: Transport, worker: str, view: Mapping[str, Any]) -> None:
        self.transport = transport
        self.worker = worker
        self.config: dict[str, Any] = dict(view)
        self.name: str = view["name"]
        self.space: dict[str, tuple[float, float]] = {
            p["name"]: (float(p["low"]), float(p["high"])) for p in view["space"]
        }
        self.names: tuple[str, ...] = tuple(self.space)
        self.budgets: tuple[int, ...] = tuple(int(b) for b in view["budgets"])
        self.goal: str = view["goal"]
        self.lease_seconds: int = int(view["lease_seconds"])

    def __repr__(self) -> str:
        return f"Study({self.name!r}, space={self.space}, budgets={list(self.budgets)}, goal={self.goal!r})"

    @property
    def _path(self) -> str:
        return f"/studies/{urllib.parse.quote(self.name, safe='')}"

    def suggest(self, *, lease_seconds: int | None = None) -> Trial:
        """The next trial to run, leased to this client's worker (a worker that already holds
        live trials gets those back first)."""
        body: dict[str, object] = {"study": self.name, "worker": self.worker}
        if lease_seconds is not None:
            body["lease_seconds"] = lease_seconds
        answer = self.transport.post("/suggest", body, keyed=True)
        (view,) = answer["trials"]
        theta = tuple(float(v) for v in view["theta"])
        return Trial(
            study=self,
            trial=int(view["trial"]),
            theta=theta,
            tau=int(view["tau"]),
            params=params_of(self.names, theta),
            phase=str(view["phase"]),
            lease_expires_at=str(view["lease_expires_at"]),
            lease_seconds=lease_seconds if lease_seconds is not None else self.lease_seconds,
        )

    def enqueue(self, params: Mapping[str, float], tau: int) -> int:
        """Queue a trial of your own choosing; the next ``suggest()`` hands it out first.
        Returns its id."""
        body = {"study": self.name, "theta": theta_of(self.names, params), "tau": int(tau)}
        return int(self.transport.post("/trials", body, keyed=True)["trial"])

    def add(self, params: Mapping[str, float], tau: int, y: float, y_var: float | None = None) -> int:
        """Import a result measured outside any trial (lab history from before the study);
        always a new replicate. Returns the observation's id."""
        body: dict[str, object] = {
            "study": self.name,
            "theta": theta_of(self.names, params),
            "tau": int(tau),
            "y": float(y),
        }
        if y_var is not None:
            body["y_var"] = float(y_var)
        (id_,) = self.transport.post("/observe", body, keyed=True)["observations"]
        return int(id_)

    def recommendation(self) -> Recommendation:
        """The design believed best at τ_max. Raises BesdError ``model_not_ready`` before the
        first observation."""
        view = self.transport.get("/recommendation", {"study": self.name})
        return Recommendation.from_view(self.names, view)

    def observations(self) -> list[Observation]:
        """The whole history, in id order."""
        rows: list[Observation] = []
        after: int | None = None
        while True:
            page = self.transport.get(f"{self._path}/observations", {"after": after, "limit": PAGE})[
                "observations"
            ]
            rows.extend(Observation.from_view(self.names, v) for v in page)
            if len(page) < PAGE:
                return rows
            after = rows[-1].id

    def trials(self, state: str | None = None) -> list[TrialRecord]:
        """Every trial (or those in one state), in id order."""
        rows: list[TrialRecord] = []
        after: int | None = None
        while True:
            query = {"state": state, "after": after, "limit": PAGE}
            page = self.transport.get(f"{self._path}/trials", query)["trials"]
            rows.extend(TrialRecord.from_view(self.names, v) for v in page)
            if len(page) < PAGE:
                return rows
            after = rows[-1].trial

    def trial_record(self, trial: int) -> TrialRecord:
        page = self.transport.get(f"{self._path}/trials", {"after": trial - 1, "limit": 1})["trials"]
        if not page or int(page[0]["trial"]) != trial:
            raise BesdError("trial_not_found", f"study {self.name} has no trial {trial}", status=404)
        return TrialRecord.from_view(self.names, page[0])

    def refresh(self) -> dict[str, Any]:
        """The server's current view of the study: trials by state, cost by budget."""
        self.config = dict(self.transport.get(self._path))
        return self.config

    def delete(self) -> None:
        """The study and its whole history are gone."""
        self.transport.delete(self._path)
