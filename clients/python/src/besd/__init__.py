"""Python client for besd, cost-aware multi-fidelity Bayesian optimisation as a service.

import besd

study = besd.Client("http://127.0.0.1:8080").create_study(
    "demo", space={"lr": (0.0, 1.0)}, budgets=[100, 300, 1000], goal="minimize")
for _ in range(20):
    with study.suggest() as trial:
        trial.report(train(trial.params, trial.tau))
print(study.recommendation().params)
"""

from .client import Client
from .errors import BesdError
from .records import BestObserved, Observation, Recommendation, Result, TrialRecord
from .study import Study
from .transport import RetryPolicy
from .trial import Trial

__all__ = [
    "BesdError",
    "BestObserved",
    "Client",
    "Observation",
    "Recommendation",
    "Result",
    "RetryPolicy",
    "Study",
    "Trial",
    "TrialRecord",
]
