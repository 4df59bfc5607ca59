"""Executors: one contract; local processes and a real Dask cluster give the same results."""

from __future__ import annotations

import json
import os
from dataclasses import replace

import pytest
from _procs import kill_all, wait_gone
from test_campaign_standin import register_standin, standin_repose

from demcal.campaign.executors import DaskExecutor, LocalExecutor, SerialExecutor
from demcal.campaign.schema import load_study
from demcal.campaign.store import Store
from demcal.campaign.tasks import execute_run
from demcal.campaign.workflow import Campaign, result_json


def _numba_threads():
    return os.environ.get("NUMBA_NUM_THREADS")


def _campaign(executor, tmp_path, name):
    register_standin()
    s = load_study()
    s = replace(s, virtual_test=replace(s.virtual_test, name="standin"))
    store = Store(tmp_path / f"{name}.sqlite")
    try:
        r = Campaign(s, store, executor, preset="quick", out_dir=tmp_path / name).run()
    finally:
        executor.shutdown()
    # every response but the paths of the pictures (each campaign has its own folder)
    runs = {x.input_hash: {k: v for k, v in x.responses.items() if k != "files"}
            for x in store.all_runs()}
    return json.loads(result_json(r)), runs


def test_contract_and_one_thread_per_worker():
    ex = LocalExecutor(workers=2)
    try:
        fs = [ex.submit(execute_run, standin_repose, {"seed": i}) for i in range(4)]
        got = [f.result() for f in ex.as_completed(fs)]
        assert len(got) == 4 and all(g["status"] == "done" for g in got)
        assert ex.submit(_numba_threads).result() == "1"
    finally:
        ex.shutdown()
    f = SerialExecutor().submit(execute_run, standin_repose, {"seed": 0}, None, None)
    assert f.result()["responses"] == standin_repose(seed=0)


def test_failed_task_comes_back_as_text():
    r = execute_run(_boom, {})
    assert r["status"] == "failed" and "ValueError: no pile" in r["error"]


def _boom():
    raise ValueError("no pile")


@pytest.mark.filterwarnings("ignore")
def test_local_processes_and_dask_cluster_agree(tmp_path):
    loc, loc_runs = _campaign(LocalExecutor(workers=2), tmp_path, "local")
    dsk, dsk_runs = _campaign(DaskExecutor("local", workers=2, processes=False), tmp_path,
                              "dask")
    assert dsk["executor"]["name"] == "dask" and loc["executor"]["name"] == "local"
    assert loc_runs == dsk_runs  # every simulation: same inputs (hash), same responses
    assert loc["calibrated"] == dsk["calibrated"]
    assert loc["validation"]["steel"]["sample"] == dsk["validation"]["steel"]["sample"]


@pytest.mark.filterwarnings("ignore")
def test_dask_by_scheduler_address():
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster:
        ex = DaskExecutor(cluster.scheduler_address)
        try:
            assert ex.workers == 2
            fs = [ex.submit(execute_run, standin_repose, {"seed": i}) for i in range(3)]
            got = {f.result()["responses"]["angle_of_repose_deg"] for f in ex.as_completed(fs)}
        finally:
            ex.shutdown()
    assert got == {standin_repose(seed=i)["angle_of_repose_deg"] for i in range(3)}


@pytest.mark.filterwarnings("ignore")
def test_dask_worker_processes_get_one_thread_and_the_caller_is_untouched():
    before = os.environ.get("NUMBA_NUM_THREADS")
    ex = DaskExecutor("local", workers=1, processes=True)
    try:
        assert ex.submit(os.getenv, "NUMBA_NUM_THREADS").result() == "1"
    finally:
        ex.shutdown()
    assert os.environ.get("NUMBA_NUM_THREADS") == before


# --------------------------------------------------------------------------- faults
def _sleep_then(x, s=0.3):
    import time

    time.sleep(s)
    return x


def _die():
    import signal

    os.kill(os.getpid(), signal.SIGKILL)


def test_a_killed_worker_fails_only_its_own_task_and_is_replaced():
    from demcal.campaign.executors import WorkerLost

    ex = LocalExecutor(workers=2)
    try:
        fs = [ex.submit(_sleep_then, 1), ex.submit(_die), ex.submit(_sleep_then, 2),
              ex.submit(_sleep_then, 3)]
        assert fs[0].result(timeout=60) == 1
        with pytest.raises(WorkerLost, match=r"worker process \d+ died \(killed by SIGKILL\)"):
            fs[1].result(timeout=60)
        assert [f.result(timeout=60) for f in fs[2:]] == [2, 3]
        assert ex.n_lost == 1 and len(ex.worker_pids()) == 2  # the pool is whole again
        assert ex.submit(_sleep_then, 4, 0.0).result(timeout=60) == 4
    finally:
        ex.shutdown()


def test_shutdown_with_cancel_stops_running_tasks_at_once():
    import time

    from demcal.campaign.executors import WorkerLost

    ex = LocalExecutor(workers=1)
    f = ex.submit(_sleep_then, 1, 60.0)
    queued = ex.submit(_sleep_then, 2, 0.0)
    while not f.running():
        time.sleep(0.01)
    pids = ex.worker_pids()
    ex.shutdown(cancel=True)
    assert queued.cancelled()
    # not waited for: had it run its 60 s, its result would be 1
    with pytest.raises(WorkerLost, match="shut down while this task ran"):
        f.result(timeout=1)
    assert wait_gone(pids, 60.0) == []


_ORPHAN_SCRIPT = """
import sys, time
from demcal.campaign.executors import LocalExecutor

def hold_the_gil():  # a C loop that never lets a Python watchdog thread run
    return sum(range(10 ** 12))

def nap():
    time.sleep(600)

if __name__ == "__main__":
    ex = LocalExecutor(workers=2)
    fs = [ex.submit(hold_the_gil), ex.submit(nap)]
    while not all(f.running() for f in fs):
        time.sleep(0.01)
    time.sleep(0.5)  # both tasks have reached their worker
    print(" ".join(map(str, ex.worker_pids())), flush=True)
    time.sleep(600)
"""


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc (Linux)")
def test_workers_die_with_a_sigkilled_parent_even_in_compiled_code(tmp_path):
    """SIGKILL leaves no handler to run in the parent: the workers must end by themselves,
    the one stuck in C code (GIL held, as in a Numba kernel) included."""
    import signal
    import subprocess
    import sys

    script = tmp_path / "orphans.py"
    script.write_text(_ORPHAN_SCRIPT)
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    pids = []
    try:
        pids = [int(x) for x in p.stdout.readline().split()]
        assert len(pids) == 2
        os.kill(p.pid, signal.SIGKILL)
        p.wait(timeout=30)
        assert wait_gone(pids, 60.0) == []
    finally:
        kill_all(pids + [p.pid])
