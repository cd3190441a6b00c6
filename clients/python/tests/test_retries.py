"""Retries through a faulty network in front of the real server: a request whose answer was
lost is applied once, a 503 or a reset is tried again, a server that is not up yet is waited for."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from typing import Callable

import pytest
from conftest import Server
from faults import FaultyProxy
from helpers import QUICK, small_study

import besd


@pytest.fixture
def proxy_for(server: Server) -> Iterator[Callable[[dict[str, list[str]]], FaultyProxy]]:
    proxies: list[FaultyProxy] = []

    def make(faults: dict[str, list[str]]) -> FaultyProxy:
        proxies.append(FaultyProxy(server.addr, faults))
        return proxies[-1]

    yield make
    for p in proxies:
        p.close()


def test_a_report_whose_answer_was_lost_counts_once(server: Server, proxy_for) -> None:  # type: ignore[no-untyped-def]
    proxy = proxy_for({"/observe": ["lose", "503"]})
    study = small_study(besd.Client(proxy.url, retry=QUICK))
    trial = study.suggest()
    trial.report(0.25)
    tries = proxy.requests("/observe")
    assert [action for *_, action in tries] == ["lose", "503", "pass"]
    assert len({key for _, _, key, _ in tries}) == 1 and tries[0][2] is not None
    assert [(o.trial, o.y) for o in study.observations()] == [(trial.trial, 0.25)]


def test_a_suggestion_whose_answer_was_lost_hands_out_one_trial(server: Server, proxy_for) -> None:  # type: ignore[no-untyped-def]
    proxy = proxy_for({"/suggest": ["lose", "reset"]})
    study = small_study(besd.Client(proxy.url, retry=QUICK))
    trial = study.suggest()
    assert len({key for _, _, key, _ in proxy.requests("/suggest")}) == 1
    assert [(t.trial, t.state) for t in study.trials()] == [(trial.trial, "pending")]


def test_a_create_is_retried_past_a_restarting_server(server: Server, proxy_for) -> None:  # type: ignore[no-untyped-def]
    proxy = proxy_for({"/studies": ["503", "503", "lose"]})
    study = small_study(besd.Client(proxy.url, retry=QUICK))
    assert [action for *_, action in proxy.requests("/studies")] == ["503", "503", "lose", "pass"]
    assert study.name == "lab"


def test_a_failure_whose_answer_was_lost_is_not_an_error(server: Server, proxy_for) -> None:  # type: ignore[no-untyped-def]
    proxy = proxy_for({"/trials/": ["lose"]})
    study = small_study(besd.Client(proxy.url, retry=QUICK))
    trial = study.suggest()
    trial.fail("sensor saturated")
    assert [action for *_, action in proxy.requests("/trials/")] == ["lose", "pass"]
    record = study.trial_record(trial.trial)
    assert (record.state, record.reason) == ("failed", "sensor saturated")


def test_a_server_that_starts_late_is_waited_for(start_server) -> None:  # type: ignore[no-untyped-def]
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        addr = f"127.0.0.1:{s.getsockname()[1]}"
    late = threading.Timer(0.5, lambda: start_server(addr=addr))
    late.start()
    started = time.monotonic()
    try:
        study = small_study(besd.Client(f"http://{addr}", retry=QUICK))
    finally:
        late.join()
    assert study.name == "lab" and time.monotonic() - started >= 0.5
