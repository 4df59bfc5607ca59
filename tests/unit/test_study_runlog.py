"""The kept-runs folder of the measurement scripts: every finished run on disk at once,
a rerun computes only what is missing, a failure is retried, a torn line is skipped."""

import io
import json
import os

from demcal.study.runlog import load_runs, run_and_keep


def square(x, fail_marker=None):
    if fail_marker is not None and not os.path.exists(fail_marker):
        open(fail_marker, "w").close()
        raise RuntimeError("first try fails")
    return {"y": x * x, "pid": os.getpid()}


def test_runs_are_kept_and_a_rerun_computes_only_what_is_missing(tmp_path):
    path = str(tmp_path / "out" / "runs.jsonl")
    marker = str(tmp_path / "failed-once")
    jobs = [("a", (2,), {"x": 2}), ("b", (3, marker), {"x": 3}), ("c", (4,), {"x": 4})]
    log = io.StringIO()
    runs = run_and_keep(jobs, square, path, workers=2, log=log,
                        describe=lambda r: f"{r['key']} -> {r['result']['y']}")
    assert set(runs) == {"a", "c"}  # b failed: reported, not written
    assert "FAILED b: RuntimeError: first try fails" in log.getvalue()
    assert "a -> 4" in log.getvalue()
    on_disk = load_runs(path)
    assert set(on_disk) == {"a", "c"} and on_disk["c"]["x"] == 4
    assert on_disk["a"]["result"]["y"] == 4 and on_disk["a"]["finished"] > 0
    log = io.StringIO()
    again = run_and_keep(jobs, square, path, workers=2, log=log)
    assert "2 runs kept" in log.getvalue() and "1 to run" in log.getvalue()
    assert again["b"]["result"]["y"] == 9
    assert again["a"]["result"]["pid"] == on_disk["a"]["result"]["pid"]  # not rerun
    with open(path, "a") as f:  # a crash in the middle of a write
        f.write(json.dumps({"key": "d", "result": {}})[:10])
    assert set(load_runs(path)) == {"a", "b", "c"}
    run_and_keep([("e", (5,), {})], square, path, workers=1, log=io.StringIO())
    assert set(load_runs(path)) == {"a", "b", "c", "e"}  # the torn line cost only itself
    assert load_runs(str(tmp_path / "none.jsonl")) == {}
