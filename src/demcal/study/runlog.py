"""A folder of kept runs: a JSON-lines file of keyed records, appended run by run.

The measurement scripts (``demcal study edem``, ``benchmarks/seed_spread.py``,
``benchmarks/repose_sensitivity.py``, ``benchmarks/liggghts/seed_spread_funnel.py``)
each run many independent simulations that take minutes. They keep every finished run
as one line of ``runs.jsonl`` (``{"key": ..., <the job's fields>, "result": ...,
"finished": unix time}``), written as soon as the run ends, so that an interrupted
measurement loses at most the runs in flight and a rerun computes only what is missing.
A failed run is reported and left out of the file: the next call retries it. (The
campaign runner keeps its runs in SQLite instead: :mod:`demcal.campaign.store`.)
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable, Iterable


def load_runs(path: str) -> dict[str, dict]:
    """The records of ``path`` by key (a later line wins); empty when the file is not
    there. A line cut short by a crash mid-write is skipped."""
    out: dict[str, dict] = {}
    if os.path.exists(path):
        with open(path) as f:
            for line in f:
                if not line.strip():
                    continue
                try:
                    rec = json.loads(line)
                except ValueError:
                    continue
                out[rec["key"]] = rec
    return out


def append_run(path: str, rec: dict) -> None:
    """Append one record as a line of ``path``; a line left torn by a crash is ended
    first, so that it costs only itself."""
    line = json.dumps(rec, default=float) + "\n"
    with open(path, "ab+") as f:
        if f.tell() > 0:
            f.seek(-1, os.SEEK_END)
            if f.read(1) != b"\n":
                line = "\n" + line
        f.write(line.encode())


def run_and_keep(jobs: Iterable[tuple[str, tuple, dict]], fn: Callable[..., dict], path: str,
                 workers: int = 2, log=sys.stderr,
                 describe: Callable[[dict], str] | None = None) -> dict[str, dict]:
    """Run ``fn(*args)`` for every job ``(key, args, fields)`` whose key ``path`` does not
    hold yet, on a pool of ``workers`` processes (``fn`` importable at module level, its
    arguments picklable), appending ``{"key", **fields, "result", "finished"}`` to
    ``path`` as each ends. Returns every record of ``path`` by key, the new ones
    included. ``describe(record)``: the line logged per finished run."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    runs = load_runs(path)
    todo = [(k, a, f) for k, a, f in jobs if k not in runs]
    print(f"{len(runs)} runs kept in {path}, {len(todo)} to run on {workers} workers",
          file=log)
    if not todo:
        return runs
    with ProcessPoolExecutor(int(workers)) as ex:
        futs = {ex.submit(fn, *a): (k, f) for k, a, f in todo}
        for fut in as_completed(futs):
            k, fields = futs[fut]
            try:
                res = fut.result()
            except Exception as exc:  # noqa: BLE001 - reported; the next call retries it
                print(f"FAILED {k}: {type(exc).__name__}: {exc}", file=log)
                continue
            rec = {"key": k, **fields, "result": res, "finished": time.time()}
            append_run(path, rec)
            runs[k] = rec
            print(describe(rec) if describe else f"{k}: done", file=log)
    return runs
