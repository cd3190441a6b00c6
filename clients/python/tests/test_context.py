"""``with study.suggest() as trial``: heartbeats while the block runs, and an ending that
matches how the block ended."""

from __future__ import annotations

import time
from typing import Any

import pytest
from conftest import Server
from helpers import QUICK, small_study

import besd


def study(server: Server, **options: Any) -> besd.Study:
    return small_study(besd.Client(server.url, retry=QUICK), **options)


def test_the_block_keeps_the_lease_alive_past_its_length(server: Server) -> None:
    s = study(server, lease_seconds=1)
    with s.suggest() as trial:
        time.sleep(2.5)
        record = s.trial_record(trial.trial)
        assert record.state == "pending"
        assert record.lease_expires_at is not None and record.lease_expires_at > trial.lease_expires_at
        trial.report(0.5)
    assert s.trial_record(trial.trial).state == "complete"


def test_without_the_block_the_same_lease_expires(server: Server) -> None:
    s = study(server, lease_seconds=1)
    trial = s.suggest()
    time.sleep(2.5)
    assert s.trial_record(trial.trial).state == "expired"


def test_an_exception_fails_the_trial_with_it_as_the_reason_and_goes_on(server: Server) -> None:
    s = study(server)
    with pytest.raises(RuntimeError, match="diverged"):
        with s.suggest() as trial:
            raise RuntimeError("loss diverged at step 7")
    record = s.trial_record(trial.trial)
    assert (record.state, record.reason) == ("failed", "RuntimeError: loss diverged at step 7")


def test_an_interrupt_gives_the_trial_back(server: Server) -> None:
    s = study(server)
    with pytest.raises(KeyboardInterrupt):
        with s.suggest() as trial:
            raise KeyboardInterrupt
    assert s.trial_record(trial.trial).state == "abandoned"


def test_a_block_that_never_reports_gives_the_trial_back(server: Server) -> None:
    s = study(server)
    with s.suggest() as trial:
        pass
    assert s.trial_record(trial.trial).state == "abandoned"


def test_fail_records_the_reason_and_ends_the_lease(server: Server) -> None:
    s = study(server)
    trial = s.suggest()
    trial.fail("instrument offline")
    assert trial.finished
    record = s.trial_record(trial.trial)
    assert (record.state, record.reason) == ("failed", "instrument offline")
    with pytest.raises(besd.BesdError) as late:
        trial.heartbeat()
    assert (late.value.status, late.value.code) == (409, "trial_finished")
