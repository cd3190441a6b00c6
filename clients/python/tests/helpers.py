"""What several test files share: a small study and a score with a known minimum."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import besd
from besd.transport import RetryPolicy

# Retries quick enough for a test, patient enough for a server that is starting.
QUICK = RetryPolicy(attempts=40, base_delay=0.02, max_delay=0.25)

SPACE = {"x": (0.0, 1.0), "y": (-2.0, 2.0)}
BUDGETS = [10, 30, 100]


def score(params: Mapping[str, float], tau: int) -> float:
    """Lowest near x = 0.3, y = 0.5; a larger budget measures it with less bias."""
    return (params["x"] - 0.3) ** 2 + 0.25 * (params["y"] - 0.5) ** 2 + 5.0 / tau


def small_study(client: besd.Client, name: str = "lab", **options: Any) -> besd.Study:
    return client.create_study(
        name, space=SPACE, budgets=BUDGETS, goal="minimize", initial_design=4, **options
    )
