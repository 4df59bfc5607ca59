"""The gpu executor (``--executor gpu``: :class:`BatchExecutor`) on its CPU backend.

The backend here is ``"cpu"``: the batched phases compiled for the CPU and run serially
(``demcal.dem.batch``), the reference of the CUDA one; the executor, the gateway and the
campaign plumbing are the same for both. The real test is the sphere drop of the bench
(:func:`demcal.virtual.bench.run_drop`): one contact with the plate, so a batched
replica follows its CPU engine run to rounding (``tests/physics/test_batch.py``: 1e-12
relative for one contact) and the measured rebound must agree as tightly.
"""

from __future__ import annotations

import importlib.util
import threading
import time
from dataclasses import replace

import pytest
from test_campaign_standin import register_standin, standin_toml

from demcal.campaign.executors import (
    BatchExecutor,
    SerialExecutor,
    check_executor,
    describe,
    make_executor,
)
from demcal.campaign.runner import Runner
from demcal.campaign.schema import RunSettings, load_study
from demcal.campaign.store import Store
from demcal.campaign.tasks import VirtualTest, register
from demcal.errors import InputError

#: the drop of the bench: height [mm] (short: the sphere starts 2 mm above contact)
HEIGHT_MM = 40.0
#: restitution of the wheat-steel pair at each design point
POINTS = (0.3, 0.45, 0.6)


def drop_bench(plate="steel", n_grains=1, seed=0, pairs=None, system=None, **_):
    """A campaign virtual test that is a real simulation: the bench's sphere drop on the
    plate; the response is the measured restitution sqrt(h_r / h_0)."""
    from demcal.virtual.bench import run_drop

    r = run_drop(shape="sphere", plate=plate, height_mm=HEIGHT_MM, pairs=pairs,
                 system=system, seed=seed)
    return {"restitution_measured": r.restitution_measured,
            "rebound_height_mm": r.rebound_height_mm, "simulated_s": r.simulated_s}


def _drop_runner(store, executor, tmp_path):
    register("drop-bench", drop_bench, version="drop-bench 1")
    s = load_study()
    s = replace(s, virtual_test=replace(s.virtual_test, name="drop-bench"),
                target=replace(s.target, response="restitution_measured"))
    return Runner(s, VirtualTest("drop-bench", drop_bench, "drop-bench 1"), store, executor,
                  tmp_path / "out")


def _specs(runner):
    return [runner.spec("screening", f"p{i}", 0, 1000 + i, "steel",
                        {"wheat-steel.restitution": e}) for i, e in enumerate(POINTS)]


@pytest.fixture(scope="module")
def drop_runs(tmp_path_factory):
    """The stage of three drops, once on the CPU engine (serial executor, its own store)
    and once as one batch (gpu executor, cpu backend, another store); then each store
    run again by the other executor."""
    tmp = tmp_path_factory.mktemp("drops")
    out = {}
    for name, make in (("serial", SerialExecutor), ("gpu", lambda: BatchExecutor("cpu", 4))):
        ex = make()
        store = Store(tmp / f"{name}.sqlite")
        run = _drop_runner(store, ex, tmp / name)
        t0 = time.perf_counter()
        got = run.run_batch("screening", _specs(run))
        wall = time.perf_counter() - t0
        ex.shutdown()
        out[name] = {"runner": run, "store": store, "responses": got, "executor": ex,
                     "wall_s": wall, "runs": {r.input_hash: r for r in store.all_runs()}}
    for name, other in (("serial", "gpu"), ("gpu", "serial")):
        ex = BatchExecutor("cpu", 4) if other == "gpu" else SerialExecutor()
        run = _drop_runner(out[name]["store"], ex, tmp / f"{name}-again")
        run.run_batch("screening", _specs(run))
        ex.shutdown()
        out[name]["again"] = run.counts()
    return out


def test_a_stage_of_drops_is_one_batch_with_the_cpu_engine_s_results(drop_runs):
    s, g = drop_runs["serial"], drop_runs["gpu"]
    # same inputs, same hashes, whichever executor ran them
    assert set(s["runs"]) == set(g["runs"]) and len(s["runs"]) == len(POINTS)
    assert all(r.status == "done" for r in g["runs"].values())
    for a, b in zip(s["responses"], g["responses"], strict=True):
        # one contact: the batch follows the CPU engine to rounding
        assert b["restitution_measured"] == pytest.approx(a["restitution_measured"],
                                                          rel=1e-9, abs=0)
        assert b["rebound_height_mm"] == pytest.approx(a["rebound_height_mm"], rel=1e-9)
    # and the drops measured their own restitution (the pair value reached each replica)
    e = [r["restitution_measured"] for r in g["responses"]]
    assert e[0] < e[1] < e[2] and e[2] - e[0] > 0.15
    # the whole stage was in flight at once: every replica in one launch
    gw = g["executor"].gateway
    assert gw.max_width == len(POINTS) and gw.launches > 10
    assert g["executor"].counts()["replica_steps"] > 0


def test_a_run_finished_by_one_executor_is_reused_by_the_other(drop_runs):
    for name in ("serial", "gpu"):
        c = drop_runs[name]["again"]
        assert (c.computed, c.reused, c.failed) == (0, len(POINTS), 0), name


def test_an_exception_fails_only_its_own_task_and_stop_takes_a_run_out():
    """Three tasks share a batch: one raises in its own thread (the others' futures are
    untouched), one is stopped while it runs (it fails at its next chunk and the batch
    goes on without it), and a drop finishes as on the CPU engine."""
    ex = BatchExecutor("cpu", width=3)
    ref = drop_bench(pairs={"wheat-steel.restitution": 0.45})
    started = threading.Event()
    try:
        long = ex.submit(_long_rest, started)
        boom = ex.submit(_boom)
        ok = ex.submit(drop_bench, pairs={"wheat-steel.restitution": 0.45})
        assert started.wait(120)
        assert ex.stop(long).startswith("taken out of the batch")
        with pytest.raises(ValueError, match="no pile"):
            boom.result(60)
        from demcal.dem.batch import BatchCancelled

        with pytest.raises(BatchCancelled, match="stopped by the campaign"):
            long.result(120)
        assert ok.result(300)["restitution_measured"] == pytest.approx(
            ref["restitution_measured"], rel=1e-9)
        assert ex.stop(ok) == "already finished"
    finally:
        ex.shutdown()


def _long_rest(started=None):
    """A sphere resting on the plate for 100 simulated seconds (far longer than the
    test): only a stop ends it."""
    from demcal.dem import Simulation, walls
    from demcal.virtual.bench import _setup

    # the drop's domain: the rest shares the drops' launches (pack.batch_key)
    b, tid, *_ = _setup("sphere", "steel", None, None, None, None,
                        ((-0.2, -0.2, -0.05), (0.2, 0.2, HEIGHT_MM * 1e-3 + 0.05)))
    b.add_wall(walls.RectPlate((0, 0, 0), (0, 0, 1), (1, 0, 0), (0.1, 0.1)), material="steel")
    b.add_body(tid, (0.0, 0.0, 0.01))
    sim = Simulation(b.finalize(), threads=1)
    while sim.t < 100.0:
        sim.run(sim.t + 1e-3)
        if started is not None:
            started.set()
    return sim.t


#: the seed of the run that never ends (a pile that never settles)
HANG_SEED = 13


def drop_or_hang(seed=0, **kw):
    """The drop of :func:`drop_bench`, but the run of seed :data:`HANG_SEED` never ends."""
    if seed == HANG_SEED:
        _long_rest()
    return drop_bench(seed=seed, **kw)


def test_a_run_past_its_timeout_is_taken_out_of_the_batch_and_the_others_finish(tmp_path):
    """``[run] timeout_s``: the runner stops the run that never ends (the gpu executor
    takes it out of the batch; it fails at its next chunk) and records it failed with
    the reason; the drops of its batch finish with the CPU engine's values."""
    ex = BatchExecutor("cpu", width=3)
    store = Store(tmp_path / "s.sqlite")
    run = _drop_runner(store, ex, tmp_path)
    run.test = VirtualTest("drop-bench", drop_or_hang, "drop-bench 1")
    run.study = run.study.with_changes(run=RunSettings(timeout_s=6.0))
    specs = _specs(run)[:2] + [run.spec("screening", "hang", 0, HANG_SEED, "steel",
                                        {"wheat-steel.restitution": 0.45})]
    got = run.run_batch("screening", specs)
    # the stopped run's thread ends at its next chunk: shutdown (waiting for every task)
    # returns at once rather than after 100 simulated seconds
    closer = threading.Thread(target=ex.shutdown)
    closer.start()
    closer.join(30)
    assert not closer.is_alive()
    assert got[2] == {} and run.counts().failed == 1 and run.counts().computed == 2
    rec = store.get(specs[2].hash)
    assert rec.status == "failed" and "timed out after 6 s" in rec.error
    assert "taken out of the batch" in rec.error
    ref = drop_bench(pairs={"wheat-steel.restitution": POINTS[0]}, seed=1000)
    assert got[0]["restitution_measured"] == pytest.approx(ref["restitution_measured"],
                                                           rel=1e-9)
    assert ex.counts()["max_width"] == 3  # the three were one batch until the stop


def _boom():
    raise ValueError("no pile")


def _count(state, lock):
    with lock:
        state["now"] += 1
        state["max"] = max(state["max"], state["now"])
    time.sleep(0.05)
    with lock:
        state["now"] -= 1
    return threading.current_thread().name


def test_width_caps_the_tasks_in_flight_and_queued_ones_can_be_dropped():
    ex = BatchExecutor("cpu", width=2)
    state, lock = {"now": 0, "max": 0}, threading.Lock()
    gate = threading.Event()
    try:
        fs = [ex.submit(_count, state, lock) for _ in range(7)]
        blocker = [ex.submit(gate.wait, 30) for _ in range(2)]
        queued = ex.submit(_count, state, lock)
        assert ex.stop(queued) == "never started" and queued.cancelled()
        names = [f.result(30) for f in fs]
        gate.set()
        assert all(f.result(30) for f in blocker)
    finally:
        ex.shutdown()
    assert state["max"] == 2 and len(set(names)) == 7  # each task its own thread
    assert ex.workers == 2 and describe(ex) == {"name": "gpu", "workers": 2, "backend": "cpu"}
    with pytest.raises(RuntimeError, match="after shutdown"):
        ex.submit(_count, state, lock)


def test_a_campaign_on_the_gpu_executor_records_it_and_matches_the_serial_one(tmp_path):
    """The stand-in campaign (no simulation: the executor's queue, threads and futures
    under a whole route) on both executors: the same runs, the same table, and the
    result says which executor ran it."""
    import json

    from demcal.campaign.workflow import Campaign, result_json

    register_standin()
    s = load_study()
    s = replace(s, virtual_test=replace(s.virtual_test, name="standin"))
    out = {}
    for name, ex in (("serial", SerialExecutor()), ("gpu", BatchExecutor("cpu", 8))):
        store = Store(tmp_path / f"{name}.sqlite")
        try:
            r = Campaign(s, store, ex, preset="quick", out_dir=tmp_path / name).run()
        finally:
            ex.shutdown()
        runs = {x.input_hash: {k: v for k, v in x.responses.items() if k != "files"}
                for x in store.all_runs()}
        out[name] = json.loads(result_json(r)), runs
    (a, ra), (b, rb) = out["serial"], out["gpu"]
    assert ra == rb and a["calibrated"] == b["calibrated"]
    assert b["executor"] == {"name": "gpu", "workers": 8, "backend": "cpu"}
    assert a["executor"] == {"name": "serial", "workers": 1}


# ----------------------------------------------------------------------------- options
def test_bad_executor_choices_are_named_before_any_run(monkeypatch):
    from numba import cuda

    monkeypatch.setattr(cuda, "is_available", lambda: False)
    cases = [
        (dict(executor="tpu"), "--executor"),
        (dict(executor="gpu"), "--gpu-backend"),  # cuda, the default, without a GPU
        (dict(executor="gpu", gpu_backend="opencl"), "--gpu-backend"),
        (dict(executor="gpu", gpu_backend="cpu", workers=0), "--workers"),
        (dict(executor="gpu", gpu_backend="cpu", scheduler="local"), "--scheduler"),
        (dict(executor="local", gpu_backend="cpu"), "--gpu-backend"),
        (dict(gpu_backend="cpu"), "--gpu-backend"),
    ]
    for kw, field in cases:
        with pytest.raises(InputError) as e:
            check_executor(**kw)
        assert e.value.field == field, (kw, str(e.value))
    with pytest.raises(InputError, match="is_available"):
        make_executor(executor="gpu")
    with pytest.raises(InputError) as e:
        BatchExecutor("cpu", width=0)
    assert e.value.field == "--workers"
    ex = make_executor(3, executor="gpu", gpu_backend="cpu")
    assert isinstance(ex, BatchExecutor) and ex.workers == 3 and ex.backend == "cpu"
    assert make_executor(executor="gpu", gpu_backend="cpu").workers == 64
    assert make_executor(executor="serial").name == "serial"


@pytest.mark.parametrize("run, field", [
    ({"executor": "tpu"}, "run.executor"),
    ({"gpu_backend": "metal"}, "run.gpu_backend"),
    ({"executor": "local", "gpu_backend": "cpu"}, "run.gpu_backend"),
    ({"executors": "gpu"}, "run.executors"),
])
def test_bad_run_settings_are_named(run, field):
    with pytest.raises(InputError) as e:
        RunSettings.from_dict(run)
    assert e.value.field == field, str(e.value)


def test_run_settings_choose_the_executor_and_enter_no_hash(tmp_path):
    from demcal.campaign.schema.run import executor_choice

    r = RunSettings.from_dict({"executor": "gpu", "gpu_backend": "cpu", "timeout_s": 60})
    assert r.to_dict() == {"timeout_s": 60.0, "executor": "gpu", "gpu_backend": "cpu"}
    assert RunSettings.from_dict(r.to_dict()) == r
    assert executor_choice(r) == ("gpu", "cpu", "run.executor", "run.gpu_backend")
    # the command line wins, and says so in the errors it names
    assert executor_choice(r, "local") == ("local", None, "--executor", "--gpu-backend")
    assert executor_choice(RunSettings(), "gpu") == ("gpu", None, "--executor",
                                                     "--gpu-backend")
    assert executor_choice(r, None, "cuda") == ("gpu", "cuda", "run.executor",
                                                "--gpu-backend")
    assert executor_choice(None) == (None, None, "run.executor", "run.gpu_backend")
    # a study with [run] executor = "gpu" asks for the same runs (hashes) as without
    s = load_study()
    spec = [Runner(st, VirtualTest("x", drop_bench, "1"), Store(tmp_path / f"{k}.sqlite"),
                   SerialExecutor(), tmp_path / str(k)).spec(
        "screening", "p", 0, 1, "steel", {"wheat-steel.restitution": 0.4})
        for k, st in enumerate((s, s.with_changes(run=r)))]
    assert spec[0].hash == spec[1].hash and spec[0].inputs == spec[1].inputs


def test_calibrate_refuses_the_gpu_executor_without_a_gpu_before_any_run(tmp_path,
                                                                        monkeypatch, capsys):
    from numba import cuda

    from demcal.cli.main import main

    monkeypatch.setattr(cuda, "is_available", lambda: False)
    study = standin_toml(tmp_path)
    out = tmp_path / "o"
    assert main(["calibrate", str(study), "--executor", "gpu", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--gpu-backend" in err and "is_available" in err
    assert not out.exists()  # nothing ran, no store
    # the study file's [run] executor: named as the study file's field
    gpu_study = standin_toml(tmp_path, edit=lambda t: t + '\n[run]\nexecutor = "gpu"\n')
    assert main(["calibrate", str(gpu_study), "--out", str(out)]) == 2
    assert "run.gpu_backend" in capsys.readouterr().err and not out.exists()
    with pytest.raises(SystemExit):  # argparse names the option and its choices
        main(["calibrate", str(study), "--executor", "tpu"])
    assert "--executor" in capsys.readouterr().err


def test_calibrate_on_the_gpu_executor_cpu_backend_records_it(tmp_path, capsys):
    import json

    from demcal.cli.main import main

    register_standin()
    study = standin_toml(tmp_path)
    out = tmp_path / "o"
    assert main(["calibrate", str(study), "--preset", "quick", "--executor", "gpu",
                 "--gpu-backend", "cpu", "--workers", "6", "--out", str(out), "--json",
                 "--quiet"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["executor"] == {"name": "gpu", "workers": 6, "backend": "cpu"}
    res = json.loads((out / "result.json").read_text())
    assert res["executor"] == j["executor"]
    assert "gpu (cpu backend) x 6" in (out / "report.md").read_text()
    # the store's invocation carries it too
    import sqlite3

    con = sqlite3.connect(out / "campaign.sqlite")
    summ = json.loads(con.execute("SELECT summary FROM invocations").fetchone()[0])
    con.close()
    assert summ["executor"]["backend"] == "cpu"


def test_level_uq_takes_the_executor_options_and_checks_them_first(tmp_path, monkeypatch,
                                                                   capsys):
    from numba import cuda

    from demcal.cli.main import main

    monkeypatch.setattr(cuda, "is_available", lambda: False)
    out = tmp_path / "uq"
    base = ["virtual", "level-uq", "--pb", str(tmp_path / "pb"), "--out", str(out)]
    assert main([*base, "--executor", "gpu"]) == 2
    assert "--gpu-backend" in capsys.readouterr().err and not out.exists()
    assert main([*base, "--executor", "gpu", "--gpu-backend", "cpu", "--dask", "local"]) == 2
    assert "--dask" in capsys.readouterr().err and not out.exists()
    assert main([*base, "--gpu-backend", "cpu"]) == 2
    assert "--gpu-backend" in capsys.readouterr().err and not out.exists()
    # and it runs on it: the fake leveling test in the executor's threads
    import json

    import numpy as np
    from test_campaign_level_uq import _campaign, fake_level

    from demcal.campaign import tasks

    monkeypatch.setitem(tasks.REGISTRY, "level", VirtualTest("level", fake_level, "fake-1"))
    b, pb, *_ = _campaign(tmp_path, np.random.default_rng(4))
    args = ["virtual", "level-uq", "--campaign", str(b), "--pb", str(pb), "--out", str(out),
            "--samples", "5", "--quiet", "--executor", "gpu", "--gpu-backend", "cpu"]
    assert main(args) == 0
    rec = json.loads((out / "level_uq.json").read_text())
    assert rec["executor"] == {"name": "gpu", "workers": 64, "backend": "cpu"}
    assert rec["runs"]["computed"] == 6
    assert main([*args[:-4], "--workers", "0"]) == 0  # serial: every run reused
    assert json.loads((out / "level_uq.json").read_text())["runs"]["reused"] == 6


@pytest.mark.parametrize("method, width", [("pb", 8), ("bayes", 1)])
def test_the_gpu_executor_asks_for_the_pinned_runs(method, width, tmp_path, monkeypatch):
    """The golden study's routes (``test_campaign_golden.py``) on the gpu executor: the
    same runs under the same hashes as pinned, the same decisions. (The Bayesian route's
    batch is ``[bayes] batch``, 0 there: as many points as workers, so it is pinned at
    one, as the serial executor it was written with.)"""
    import json

    from test_campaign_golden import GOLDEN, campaign_record

    from demcal.campaign import executors

    made = []
    monkeypatch.setattr(executors, "SerialExecutor",
                        lambda: made.append(BatchExecutor("cpu", width)) or made[-1])
    got, want = campaign_record(method, tmp_path), json.loads(GOLDEN.read_text())[method]
    assert len(made) == 1 and made[0]._n == len(want["runs"])  # every run in its thread
    assert got["runs"] == want["runs"] and got["decisions"] == want["decisions"]


@pytest.mark.skipif(importlib.util.find_spec("numba_cuda") is None,
                    reason="numba-cuda is not installed")
def test_the_cuda_backend_under_the_simulator_runs_a_stage_as_one_launch():
    """``make_executor(executor="gpu")``, its default backend cuda: the CUDA kernel under
    numba-cuda's simulator (in a process of its own: the switch must precede the first
    import of numba.cuda) runs a stage of two impacts in one launch; the runs' hashes are
    those of the serial executor, their velocities those of the CPU engine to rounding,
    and the CPU engine then reuses both."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1")
    p = subprocess.run([sys.executable, str(Path(__file__).parent / "_gpu_executor_sim_case.py")],
                       env=env, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert r["executor"] == {"name": "gpu", "workers": 2, "backend": "cuda"}
    assert r["hashes_equal"] and r["gpu_counts"]["computed"] == 2
    assert r["gateway"]["max_width"] == 2 and r["gateway"]["launches"] >= 1
    assert r["steps"] == [120, 120] and r["rel"] < 1e-12
    assert abs(r["speeds"][0] - r["speeds"][1]) > 1e-3  # each run had its own pairs
    assert r["again"]["computed"] == 0 and r["again"]["reused"] == 2


def test_pyplot_figures_are_opened_and_closed_one_thread_at_a_time():
    """The gpu executor's runs draw their pictures in threads that finish together, and
    pyplot's figure registry is global (two threads opening figures at once can get the
    same one: :func:`guard_pyplot`). With the executor's guard, a thread's
    ``plt.figure`` / ``plt.subplots`` / ``plt.close`` waits while another holds the
    registry, and each figure is its own."""
    import matplotlib.pyplot as plt

    from demcal.campaign import executors

    BatchExecutor("cpu", 1)  # installs the guard, once
    executors.guard_pyplot()
    assert not hasattr(plt.figure.__wrapped__, "__wrapped__")
    done = {}

    def draw(name):
        if name == "close":
            plt.close(done.pop("fig"))
        else:
            done["fig"] = plt.figure(figsize=(1, 1)) if name == "figure" else \
                plt.subplots(figsize=(1, 1))[0]
        done[name] = True

    for name in ("figure", "close", "subplots", "close"):
        with executors._PYPLOT_LOCK:  # another thread is in the registry
            t = threading.Thread(target=draw, args=(name,))
            t.start()
            t.join(0.3)
            assert t.is_alive() and name not in done, name  # it waits
        t.join(10)
        assert done.pop(name), name
    figs = []
    ts = [threading.Thread(target=lambda: figs.append(plt.figure(figsize=(1, 1))))
          for _ in range(8)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert len({id(f) for f in figs}) == 8 and len({f.number for f in figs}) == 8
    for f in figs:
        plt.close(f)
