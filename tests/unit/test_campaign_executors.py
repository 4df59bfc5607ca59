"""Executors: one contract; local processes and a real Dask cluster give the same results."""

from __future__ import annotations

import json
import os
from dataclasses import replace

import pytest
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
