"""The lab loop against the real server: create or open, suggest, report, read back."""

from __future__ import annotations

import threading
from typing import Any

import pytest
from conftest import Server
from helpers import BUDGETS, QUICK, SPACE, score, small_study

import besd


def client(server: Server, **options: Any) -> besd.Client:
    return besd.Client(server.url, retry=QUICK, **options)


def test_a_lab_loop_reports_every_trial_once_and_recommends_inside_the_box(server: Server) -> None:
    study = small_study(client(server))
    seen = []
    for _ in range(10):
        with study.suggest() as trial:
            assert set(trial.params) == {"x", "y"}
            assert trial.tau in BUDGETS
            assert list(trial.params.values()) == list(trial.theta)
            trial.report(score(trial.params, trial.tau), y_var=0.01)
            seen.append((trial.trial, trial.params, trial.tau))
    observations = study.observations()
    assert [(o.trial, o.params, o.tau) for o in observations] == seen
    assert [o.y for o in observations] == [score(p, tau) for _, p, tau in seen]
    assert all(o.y_var == 0.01 for o in observations)
    assert len({o.trial for o in observations}) == 10
    assert [t.state for t in study.trials()] == ["complete"] * 10
    best = study.recommendation()
    assert best.n == 10
    assert best.tau == 100
    assert best.cumulative_cost == sum(tau for _, _, tau in seen)
    for name, (low, high) in SPACE.items():
        assert low <= best.params[name] <= high
    assert best.best_observed is not None
    at_top = [o.y for o in observations if o.tau == 100]
    if at_top:
        assert best.best_observed.y == min(at_top)


def test_an_identical_create_opens_the_study_and_another_spec_is_refused(server: Server) -> None:
    c = client(server)
    first = small_study(c)
    again = small_study(c)
    assert again.name == first.name and again.config["created_at"] == first.config["created_at"]
    opened = c.study("lab")
    assert opened.space == SPACE and opened.budgets == tuple(BUDGETS) and opened.goal == "minimize"
    with pytest.raises(besd.BesdError) as refused:
        c.create_study("lab", space=SPACE, budgets=[10, 100], goal="minimize")
    assert (refused.value.status, refused.value.code) == (409, "study_exists")


def test_params_are_named_in_the_order_of_the_space(server: Server) -> None:
    study = client(server).create_study(
        "order", space={"b": (0, 1), "a": (10, 20)}, budgets=[5], goal="maximize"
    )
    queued = study.enqueue({"a": 12.5, "b": 0.25}, tau=5)
    trial = study.suggest()
    assert (trial.trial, trial.phase) == (queued, "user")
    assert trial.theta == (0.25, 12.5)
    assert trial.params == {"b": 0.25, "a": 12.5}
    with pytest.raises(ValueError):
        study.enqueue({"a": 12.5}, tau=5)


def test_checkpoints_count_at_each_budget_the_run_passes(server: Server) -> None:
    study = small_study(client(server), name="ckpt", checkpoints=True)
    queued = study.enqueue({"x": 0.5, "y": 0.0}, tau=100)
    with study.suggest() as trial:
        assert trial.trial == queued
        trial.checkpoint(10, 0.9)
        trial.checkpoint(30, 0.6)
        assert not trial.finished
        trial.report(0.4)
        assert trial.finished
    record = study.trial_record(queued)
    assert record.state == "complete"
    assert [(r.tau, r.y) for r in record.results] == [(10, 0.9), (30, 0.6), (100, 0.4)]
    assert [(o.trial, o.tau) for o in study.observations()] == [(queued, 10), (queued, 30), (queued, 100)]


def test_lab_history_is_imported_without_a_trial(server: Server) -> None:
    study = small_study(client(server))
    first = study.add({"x": 0.1, "y": 0.9}, tau=100, y=0.35)
    second = study.add({"x": 0.1, "y": 0.9}, tau=100, y=0.37, y_var=0.001)
    assert [(o.id, o.trial, o.y, o.y_var) for o in study.observations()] == [
        (first, None, 0.35, None),
        (second, None, 0.37, 0.001),
    ]
    assert study.recommendation().n == 2


def test_workers_in_parallel_never_share_or_lose_a_trial(server: Server) -> None:
    study_name = small_study(client(server), name="par").name
    done: list[int] = []
    errors: list[BaseException] = []

    def work(i: int) -> None:
        try:
            study = client(server, worker=f"w{i}").study(study_name)
            for _ in range(3):
                with study.suggest() as trial:
                    trial.report(score(trial.params, trial.tau))
                    done.append(trial.trial)
        except BaseException as e:  # surfaced by the assertion below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert len(done) == 12 and len(set(done)) == 12
    study = client(server).study(study_name)
    assert sorted(o.trial for o in study.observations() if o.trial is not None) == sorted(done)
    assert {t.worker for t in study.trials()} == {f"w{i}" for i in range(4)}
