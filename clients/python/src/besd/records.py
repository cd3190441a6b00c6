"""What the server reports about a study, as typed values with θ also by parameter name.

The server sends θ as an array in the order of the study's space; ``params`` names it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

Params = dict[str, float]


def params_of(names: Sequence[str], theta: Sequence[float]) -> Params:
    if len(names) != len(theta):
        raise ValueError(f"theta has {len(theta)} coordinates for {len(names)} parameters")
    return dict(zip(names, theta))


def theta_of(names: Sequence[str], params: Mapping[str, float]) -> list[float]:
    """θ in the space's order; every parameter must be given, and nothing else."""
    unknown = sorted(set(params) - set(names))
    missing = [n for n in names if n not in params]
    if unknown or missing:
        raise ValueError(f"params must name exactly {list(names)}: missing {missing}, unknown {unknown}")
    return [float(params[n]) for n in names]


def _theta(view: Mapping[str, Any]) -> tuple[float, ...]:
    return tuple(float(v) for v in view["theta"])


@dataclass(frozen=True)
class Observation:
    """One row of a study's history; ``trial`` is None for an import."""

    id: int
    params: Params
    theta: tuple[float, ...]
    tau: int
    y: float
    y_var: float | None
    trial: int | None
    created_at: str

    @classmethod
    def from_view(cls, names: Sequence[str], view: Mapping[str, Any]) -> Observation:
        theta = _theta(view)
        return cls(
            id=int(view["id"]),
            params=params_of(names, theta),
            theta=theta,
            tau=int(view["tau"]),
            y=float(view["y"]),
            y_var=view.get("y_var"),
            trial=view.get("trial"),
            created_at=str(view["created_at"]),
        )


@dataclass(frozen=True)
class BestObserved:
    params: Params
    theta: tuple[float, ...]
    tau: int
    y: float


@dataclass(frozen=True)
class Recommendation:
    """The design believed best at τ_max: the posterior mean there (and its standard deviation,
    None for hyperband and random), what the study has cost, and, for besd, the largest gain per
    cost one more experiment can bring (a stopping signal)."""

    params: Params
    theta: tuple[float, ...]
    mean: float
    std: float | None
    tau: int
    n: int
    cumulative_cost: float
    best_gain_per_cost: float | None
    best_observed: BestObserved | None

    @classmethod
    def from_view(cls, names: Sequence[str], view: Mapping[str, Any]) -> Recommendation:
        theta = _theta(view)
        best = view.get("best_observed")
        best_observed = None
        if best is not None:
            best_theta = _theta(best)
            best_observed = BestObserved(
                params=params_of(names, best_theta),
                theta=best_theta,
                tau=int(best["tau"]),
                y=float(best["y"]),
            )
        return cls(
            params=params_of(names, theta),
            theta=theta,
            mean=float(view["mean"]),
            std=view.get("std"),
            tau=int(view["tau"]),
            n=int(view["n"]),
            cumulative_cost=float(view["cumulative_cost"]),
            best_gain_per_cost=view.get("best_gain_per_cost"),
            best_observed=best_observed,
        )


@dataclass(frozen=True)
class Result:
    tau: int
    y: float
    y_var: float | None


@dataclass(frozen=True)
class TrialRecord:
    """A trial as the server keeps it: its state (queued, pending, complete, abandoned,
    failed, expired), who ran it, why it failed, and every result it reported."""

    trial: int
    params: Params
    theta: tuple[float, ...]
    tau: int
    state: str
    phase: str
    worker: str | None
    reason: str | None
    lease_expires_at: str | None
    results: tuple[Result, ...]

    @classmethod
    def from_view(cls, names: Sequence[str], view: Mapping[str, Any]) -> TrialRecord:
        theta = _theta(view)
        return cls(
            trial=int(view["trial"]),
            params=params_of(names, theta),
            theta=theta,
            tau=int(view["tau"]),
            state=str(view["state"]),
            phase=str(view["phase"]),
            worker=view.get("worker"),
            reason=view.get("reason"),
            lease_expires_at=view.get("lease_expires_at"),
            results=tuple(
                Result(tau=int(r["tau"]), y=float(r["y"]), y_var=r.get("y_var")) for r in view["results"]
            ),
        )
