"""Every refusal is one exception type with the server's status, code and message."""

from __future__ import annotations

import math
import socket
from typing import Callable

import pytest
from conftest import Server
from helpers import QUICK, SPACE, small_study

import besd
from besd import RetryPolicy


def test_the_token_comes_from_the_argument_or_the_environment(start_server, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    server = start_server(token="s3cret")
    monkeypatch.delenv("BESD_TOKEN", raising=False)
    with pytest.raises(besd.BesdError) as missing:
        besd.Client(server.url, retry=QUICK).create_study("t", space=SPACE, budgets=[1], goal="minimize")
    assert (missing.value.status, missing.value.code) == (401, "unauthorized")
    with pytest.raises(besd.BesdError) as wrong:
        besd.Client(server.url, token="guess", retry=QUICK).create_study(
            "t", space=SPACE, budgets=[1], goal="minimize"
        )
    assert wrong.value.status == 401
    assert "guess" not in str(wrong.value)
    study = besd.Client(server.url, token="s3cret", retry=QUICK).create_study(
        "t", space=SPACE, budgets=[1], goal="minimize"
    )
    monkeypatch.setenv("BESD_TOKEN", "s3cret")
    assert besd.Client(server.url, retry=QUICK).study("t").config["created_at"] == study.config["created_at"]


def test_invalid_and_missing_things_carry_the_server_code(server: Server) -> None:
    c = besd.Client(server.url, retry=QUICK)
    cases: list[tuple[Callable[[], object], int, str]] = [
        (
            lambda: c.create_study("bad", space={"x": (1.0, 0.0)}, budgets=[1], goal="minimize"),
            422,
            "invalid_spec",
        ),
        (lambda: c.study("nope"), 404, "study_not_found"),
        (lambda: small_study(c, name="empty").recommendation(), 409, "model_not_ready"),
    ]
    for call, status, code in cases:
        with pytest.raises(besd.BesdError) as refused:
            call()
        assert (refused.value.status, refused.value.code) == (status, code)
        assert refused.value.message and code in str(refused.value)


def test_a_second_different_result_is_a_conflict_and_the_same_one_a_no_op(server: Server) -> None:
    study = small_study(besd.Client(server.url, retry=QUICK))
    trial = study.suggest()
    trial.report(0.42, y_var=0.01)
    trial.report(0.42, y_var=0.01)
    with pytest.raises(besd.BesdError) as conflict:
        trial.report(0.40)
    assert (conflict.value.status, conflict.value.code) == (409, "conflicting_result")
    assert [o.y for o in study.observations()] == [0.42]


def test_a_score_that_is_not_a_number_is_refused_before_it_is_sent(server: Server) -> None:
    study = small_study(besd.Client(server.url, retry=QUICK))
    trial = study.suggest()
    for bad in (math.nan, math.inf):
        with pytest.raises(ValueError, match="finite"):
            trial.report(bad)
    assert study.observations() == []


def test_a_server_that_never_answers_is_unreachable_after_the_retries() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    client = besd.Client(
        f"http://127.0.0.1:{port}", retry=RetryPolicy(attempts=3, base_delay=0.01, max_delay=0.02)
    )
    with pytest.raises(besd.BesdError) as gone:
        client.study("any")
    assert (gone.value.status, gone.value.code, gone.value.attempts) == (None, "unreachable", 3)
    assert "Connection refused" in gone.value.message


def test_a_url_that_is_not_http_is_refused_at_once() -> None:
    with pytest.raises(ValueError):
        besd.Client("ftp://example")
