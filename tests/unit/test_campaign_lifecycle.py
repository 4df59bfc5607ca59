"""Stop signals (campaign/lifecycle.py), in this process: each one stops the block, and
from the first on, a second one during the clean-up is ignored."""

from __future__ import annotations

import os
import signal
import time

import pytest

from demcal.campaign.lifecycle import STOP_SIGNALS, Interrupted, restore_signals, stop_signals


def _wait_for_signal():
    for _ in range(100):  # the handler raises within the first sleep
        time.sleep(0.01)


@pytest.mark.parametrize("sig", STOP_SIGNALS)
def test_each_stop_signal_raises_interrupted_with_its_number(sig):
    before = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    try:
        with pytest.raises(Interrupted) as e, stop_signals():
            os.kill(os.getpid(), sig)
            _wait_for_signal()
        assert e.value.signum == sig and e.value.name == signal.Signals(sig).name
    finally:
        restore_signals()
    assert {s: signal.getsignal(s) for s in STOP_SIGNALS} == before


def test_a_second_signal_during_the_clean_up_is_ignored():
    before = {s: signal.getsignal(s) for s in STOP_SIGNALS}  # SIG_IGN under nohup
    cleaned = []
    try:
        with pytest.raises(Interrupted) as e, stop_signals():
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                _wait_for_signal()
            except Interrupted:
                # the clean-up: without the handling, this second signal raised a
                # second Interrupted here and cut it short
                os.kill(os.getpid(), signal.SIGINT)
                _wait_for_signal()
                cleaned.append(True)
                raise
        assert e.value.signum == signal.SIGTERM and cleaned == [True]
        # after the block the stop signals stay ignored: the caller's clean-up and its
        # message run whole
        assert all(signal.getsignal(s) is signal.SIG_IGN for s in STOP_SIGNALS)
    finally:
        restore_signals()
    assert {s: signal.getsignal(s) for s in STOP_SIGNALS} == before


def test_a_block_without_a_signal_restores_the_handlers():
    before = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    with stop_signals():
        pass
    assert {s: signal.getsignal(s) for s in STOP_SIGNALS} == before


def _dispositions():
    return {s.name: repr(signal.getsignal(s)) for s in STOP_SIGNALS}


def test_a_worker_started_during_a_campaign_does_not_inherit_its_handlers():
    # a forked worker inherited the campaign's stop handlers: stopped by SIGTERM, it raised
    # Interrupted inside its pipe read and printed a traceback (seen with a full disk)
    from demcal.campaign.executors import LocalExecutor

    with stop_signals():
        ex = LocalExecutor(workers=1)
        try:
            got = ex.submit(_dispositions).result(timeout=60)
        finally:
            ex.shutdown()
    assert got["SIGTERM"] == repr(signal.SIG_DFL)
    assert got["SIGINT"] == repr(signal.SIG_IGN) and got.get("SIGHUP") == repr(signal.SIG_IGN)


def test_a_stop_signal_while_a_run_is_being_submitted_marks_it_interrupted(tmp_path):
    """The runner marks a run ``running`` in the store before its executor holds it; a
    stop signal in that window (the fault tests' group Ctrl-C hit it on a loaded CI
    machine) must leave it ``interrupted`` like every run in flight, not ``running``."""
    from demcal.campaign.executors import SerialExecutor
    from demcal.campaign.runner import Runner
    from demcal.campaign.schema import load_study
    from demcal.campaign.store import Store
    from demcal.campaign.tasks import VirtualTest

    class StoppedAtSecondSubmit(SerialExecutor):
        n = 0

        def submit(self, fn, *args, **kwargs):
            self.n += 1
            if self.n == 2:
                raise Interrupted(signal.SIGINT)
            return super().submit(fn, *args, **kwargs)

    def instant(plate="steel", n_grains=0, seed=0, pairs=None, **_):
        return {"angle_of_repose_deg": 30.0, "n_grains": 1, "simulated_s": 1.0,
                "kinetic_energy_j": 0.0, "dt_s": 1e-5}

    study = load_study(None)
    store = Store(tmp_path / "s.sqlite")
    run = Runner(study, VirtualTest("instant", instant, "instant-1"), store,
                 StoppedAtSecondSubmit(), tmp_path / "out")
    specs = [run.spec("stage", f"p{k}", 0, k, "steel", {"wheat-steel.static_friction": 0.5})
             for k in range(3)]
    with pytest.raises(Interrupted):
        run.run_batch("stage", specs)
    assert [store.get(s.hash).status for s in specs[:2]] == ["done", "interrupted"]
    assert store.get(specs[2].hash) is None  # never submitted
    assert run.n_interrupted == 1
