"""The runner of one campaign invocation: its store, executor, progress and decision log.

Every stage of every route simulates through :meth:`Runner.run_batch` and records its
choices with :meth:`Runner.decide`; nothing else in a campaign touches the store or the
executor. A run is described by a :class:`RunSpec` (:meth:`Runner.spec`), whose input
hash is the store's key: the same inputs, asked for by any stage of any route or
invocation, are simulated once.

Seeds follow one rule, :func:`run_seed`: ``base + 100000 x block + 100 x point +
replicate``, where the base is the stage's (``[seeds]``), the block a screening group,
plate or target, and the point a design point (or path step). Changing the number of
replicates, or adding a stage, keeps every other run's inputs, and its hash, unchanged.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from demcal.errors import DemcalError

from .progress import CampaignProgress
from .store import Store, input_hash
from .tasks import VirtualTest, accepts, execute_run


class CampaignIncomplete(DemcalError):
    """Some runs of a stage failed; they are kept in the store and retried next time."""


def run_seed(base: int, block: int = 0, point: int = 0, replicate: int = 0) -> int:
    """The seed of a run: ``base + 100000 x block + 100 x point + replicate``."""
    return int(base + 100000 * block + 100 * point + replicate)


@dataclass(frozen=True)
class RunSpec:
    """One simulation a stage asks for: where it belongs, its seed and plate, the
    calibrated coefficients, the full inputs and their hash (the store's key)."""

    stage: str
    design_point: str
    replicate: int
    seed: int
    plate: str
    parameters: dict[str, float]
    inputs: dict
    hash: str
    picture: bool = False

    @property
    def label(self) -> str:
        return f"{self.stage}/{self.design_point}/r{self.replicate} ({self.hash[:8]})"


@dataclass(frozen=True)
class Decision:
    """One entry of the decision log: what a stage chose, why, and the numbers behind it."""

    stage: str
    what: str
    why: str
    numbers: dict

    def to_dict(self) -> dict:
        return {"stage": self.stage, "what": self.what, "why": self.why,
                "numbers": self.numbers}

    @classmethod
    def from_dict(cls, d: dict) -> Decision:
        return cls(d["stage"], d["what"], d["why"], dict(d.get("numbers") or {}))


@dataclass(frozen=True)
class RunCounts:
    """Simulations of one invocation: computed now, reused from the store, failed."""

    computed: int
    reused: int
    failed: int

    @property
    def total(self) -> int:
        return self.computed + self.reused

    def to_dict(self) -> dict:
        return {"computed": self.computed, "reused": self.reused, "failed": self.failed,
                "total": self.total}

    @classmethod
    def from_dict(cls, d: dict) -> RunCounts:
        return cls(int(d["computed"]), int(d["reused"]), int(d.get("failed", 0)))


class Runner:
    """Simulations and decisions of one invocation (the store and executor belong to it).

    Parameters
    ----------
    study : the study as its preset runs it.
    test : the registered virtual test (:func:`demcal.campaign.tasks.get_test`).
    store : the SQLite store (shared across invocations: the resume point).
    executor : LocalExecutor / DaskExecutor / SerialExecutor.
    out_dir : folder for per-run pictures and progress files.
    stream : where progress goes (``None``: silent).
    invocation : the store's invocation id (recorded with each run it submits).
    """

    def __init__(self, study, test: VirtualTest, store: Store, executor, out_dir: Path,
                 stream=None, progress_interval: float = 10.0, invocation: int | None = None):
        self.study = study
        self.test = test
        self.store = store
        self.executor = executor
        self.invocation = invocation
        self.engine_version = test.engine_version()
        self.out_dir = Path(out_dir)
        self.progress = CampaignProgress(
            self.out_dir / "progress", workers=getattr(executor, "workers", 1),
            stream=stream, interval=progress_interval,
        )
        #: the physical system every run simulates: the study's particle, grain,
        #: materials and pair table, the particle at the test's simulation shear modulus
        self.system = study.system.with_shear_modulus(study.virtual_test.shear_modulus,
                                                      "virtual_test.shear_modulus")
        self._system_dict = self.system.to_dict()  # builds (fits) the grain, once, here
        self.decisions: list[Decision] = []
        self.n_computed = self.n_reused = self.n_failed = self.n_interrupted = 0
        self.failures: list[str] = []  # per batch with failed runs: "label: reason; ..."
        self._walls: list[float] | None = None  # wall times of finished runs [s]

    @property
    def workers(self) -> int:
        return self.progress.workers

    def counts(self) -> RunCounts:
        return RunCounts(self.n_computed, self.n_reused, self.n_failed)

    def say(self, text: str) -> None:
        self.progress.say(text)

    def close(self) -> None:
        self.progress.close()

    # ------------------------------------------------------------------ decisions
    def decide(self, stage: str, what: str, why: str, **numbers) -> None:
        """Log a choice (``numbers``: what it rests on, made JSON-safe)."""
        self.decisions.append(Decision(stage, what, why, jsonable(numbers)))
        self.progress.say(f"-> {stage}: {what} ({why})")

    # ------------------------------------------------------------------ runs
    def spec(self, stage: str, point: str, rep: int, seed: int, plate: str,
             params: dict[str, float], picture: bool = False) -> RunSpec:
        """The run of ``params`` on ``plate``; its hash covers every input the simulation
        receives: the test and its code, plate, grain count, seed, options, apparatus, the
        calibrated coefficients and the whole system (particle, grain as built, materials
        as simulated, pair table)."""
        vt = self.study.virtual_test
        inputs = {
            "test": vt.name,
            "engine_version": self.engine_version,
            "plate": plate,
            "n_grains": vt.n_grains,
            "seed": int(seed),
            "options": vt.options,
            "apparatus": vt.apparatus,
            "pairs": {k: float(v) for k, v in sorted(params.items())},
            "system": self._system_dict,
        }
        return RunSpec(stage, point, rep, int(seed), plate, dict(params), inputs,
                       input_hash(inputs), picture)

    def kwargs(self, s: RunSpec) -> dict:
        """The keyword arguments the virtual test's function gets for ``s``."""
        vt = self.study.virtual_test
        kw = {"plate": s.plate, "n_grains": vt.n_grains, "seed": s.seed,
              "pairs": dict(s.parameters)}
        if accepts(self.test.fn, "system"):  # the particle's modulus is the system's
            kw["system"] = self.system
        elif vt.shear_modulus is not None:
            kw["shear_modulus"] = vt.shear_modulus
        if vt.apparatus and accepts(self.test.fn, "apparatus"):
            kw["apparatus"] = dict(vt.apparatus)
        kw.update(vt.options)
        return kw

    def run_batch(self, name: str, specs: list[RunSpec], planned_left: int = 0) -> list[dict]:
        """Responses of every spec: from the store when done, else computed now.

        A run whose worker was lost (killed, out of memory) is submitted once more, to
        another worker; lost again, it fails with both reasons. A failed run is kept in
        the store with its error text (the next invocation computes it again) and gives
        ``{}`` here: its design point counts as missing, as an unmeasurable one does, and
        the campaign goes on unless a stage has too many missing points. On SIGINT or
        SIGTERM (KeyboardInterrupt), results already back are recorded and the runs in
        flight are marked ``interrupted``.
        """
        todo, out = [], {}
        for s in specs:
            rec = self.store.get(s.hash)
            if rec is not None and rec.status == "done":
                out[s.hash] = rec.responses
            elif s.hash not in {t.hash for t in todo}:
                todo.append(s)
        reused = len(specs) - len(todo)
        self.n_reused += reused
        self.progress.start_stage(name, len(specs), reused, planned_left)
        failed: list[tuple[RunSpec, str | None]] = []
        self._compute(todo, out, failed)
        if failed:
            self._report_failures(name, failed, len(failed) == len(todo) == len(specs))
        return [out.get(s.hash, {}) for s in specs]

    def _compute(self, todo: list[RunSpec], out: dict, failed: list) -> None:
        """Submit ``todo`` and record each result as it comes back (``out``: hash ->
        responses of the runs done; ``failed``: (spec, error text) of the others).

        At most one run per worker is in flight, so that a run's clock starts when it is
        submitted; a run past its timeout (``[run] timeout_s``, or the default from the
        per-run estimate: :class:`~demcal.campaign.schema.run.RunSettings`) is failed
        with its reason, its worker stopped, and the others go on."""
        live: dict[Any, RunSpec] = {}  # future -> spec, until its result is recorded
        started: dict[Any, float] = {}  # future -> when it was submitted (monotonic)
        tries: dict[str, list[str]] = {}  # hash -> reasons its workers were lost
        queue = list(todo)
        # the run being submitted: _submit marks it running in the store before its
        # future exists, so a stop signal in between must still mark it interrupted
        submitting: RunSpec | None = None
        try:
            while queue or live:
                while queue and len(live) < max(1, self.workers):
                    submitting = queue.pop(0)
                    started.update(dict.fromkeys(self._submit(submitting, live),
                                                 time.monotonic()))
                    submitting = None
                self._wait_one(list(live))
                for f in [f for f in live if f.done()]:
                    s = live.pop(f)
                    res = _result_of(f)
                    if res.get("lost") and not tries.get(s.hash):
                        tries[s.hash] = [res["error"]]
                        self.progress.say(f"   {s.label}: {res['error']}; running it again "
                                          "on another worker")
                        queue.insert(0, s)
                        continue
                    if res.get("lost") and tries.get(s.hash):
                        res["error"] = (f"{tries[s.hash][0]}; run again on another worker: "
                                        f"{res['error']}")
                    self._record(s, res, out, failed)
                self._time_out(live, started, out, failed)
        except KeyboardInterrupt:
            for f, s in list(live.items()):  # finished while the signal came: keep them
                if f.done() and not f.cancelled() and f.exception() is None:
                    self._record(s, _result_of(f), out, failed)
                    del live[f]
            hashes = {s.hash for s in live.values()} | (
                {submitting.hash} if submitting is not None else set())
            self.n_interrupted += self.store.mark_interrupted(
                sorted(hashes), "interrupted (stop signal) while running")
            raise

    def timeout(self) -> float | None:
        """The timeout [s] of a run submitted now (None: none yet)."""
        from .schema.run import RunSettings

        if self._walls is None:  # the store's finished runs: the plan's estimate
            self._walls = list(self.store.done_wall_times())
        return (self.study.run or RunSettings()).timeout(self._walls)

    def _wait_one(self, futures: list, tick: float = 0.5) -> None:
        """Until one of ``futures`` is done, or ``tick`` seconds."""
        if not futures or any(f.done() for f in futures):
            return
        try:
            next(iter(self.executor.as_completed(futures, timeout=tick)))
        except (TimeoutError, StopIteration):
            pass

    def _time_out(self, live: dict, started: dict, out: dict, failed: list) -> None:
        """Fail the runs in ``live`` past their timeout and stop their workers."""
        limit = self.timeout()
        if limit is None:
            return
        now = time.monotonic()
        for f in [f for f in live if now - started[f] > limit]:
            s = live.pop(f)
            stop = getattr(self.executor, "stop", None)
            how = stop(f) if stop is not None else "left running"
            self._record(s, {"status": "failed", "responses": None, "wall_s": now - started[f],
                             "error": f"timed out after {limit:g} s ([run] timeout_s); its "
                                      f"worker was {how}"}, out, failed)

    def _report_failures(self, name: str, failed: list, every_run: bool) -> None:
        """Record the failed runs of a batch; stop when every run of the stage failed."""
        text = "; ".join(f"{s.label}: {(e or '?').splitlines()[0]}" for s, e in failed[:5])
        self.failures.append(text)
        if every_run:
            raise CampaignIncomplete(
                f"every run of stage {name} failed (kept in the store with their error "
                f"text; run the command again to retry them): {text}")
        self.decide(
            name, f"{len(failed)} run(s) failed; their design points count as missing",
            "kept in the store with their error text, computed again by the next "
            f"invocation: {text}", failed=[s.label for s, _ in failed])

    def _submit(self, s: RunSpec, live: dict) -> dict:
        self.store.mark_running(
            s.hash, stage=s.stage, design_point=s.design_point, replicate=s.replicate,
            seed=s.seed, test=self.test.name, plate=s.plate, parameters=s.parameters,
            inputs=s.inputs, engine_version=self.engine_version, invocation=self.invocation,
        )
        run_dir = str(self.out_dir / "runs" / s.hash[:16]) if s.picture else None
        f = self.executor.submit(
            execute_run, self.test.fn, self.kwargs(s), self.progress.path_for(s.hash),
            run_dir,
        )
        live[f] = s
        self.progress.submitted(s.hash, s.label)
        return {f: s}

    def _record(self, s: RunSpec, res: dict, out: dict, failed: list) -> None:
        if res["status"] == "done":
            resp = res["responses"] or {}
            r = resp.get(self.study.target.response)
            if r is None or (isinstance(r, int | float) and not math.isfinite(r)):
                # the simulation finished but its response could not be measured (e.g. a
                # pile too flat for the flank fits): kept as done, never recomputed for
                # the same inputs; the stage drops the point and records it
                res = {**res, "error": f"no measurable {self.study.target.response} "
                                       f"({r!r})"}
            elif not isinstance(r, int | float):
                res = {**res, "status": "failed",
                       "error": f"response {self.study.target.response!r} is not a "
                                f"number: {r!r}"}
        res.pop("lost", None)
        self.store.finish(s.hash, res)
        self.progress.finished(s.hash, s.label, res)
        if res["status"] == "done":
            self.n_computed += 1
            out[s.hash] = res["responses"]
            if self._walls is not None and res.get("wall_s") is not None:
                self._walls.append(float(res["wall_s"]))
        else:
            self.n_failed += 1
            failed.append((s, res.get("error")))

    # ------------------------------------------------------------------ responses
    def responses(self, results: list[dict]) -> np.ndarray:
        """The target response of each run as floats; NaN where the test could not
        measure one."""
        key = self.study.target.response
        return np.array([np.nan if r.get(key) is None else float(r[key]) for r in results])

    def means(self, label: str, reps: np.ndarray, names: list[str], min_left: int) -> tuple:
        """Mean of the finite replicates per design point (rows of ``reps``), and the
        points kept.

        A point without a finite replicate is dropped and the drop recorded; more than
        ``max_missing`` of the points missing, or fewer than ``min_left`` left, stops the
        campaign (the analysis would not be worth reading).
        """
        ok = np.isfinite(reps)
        keep = ok.any(axis=1)
        with np.errstate(invalid="ignore"):
            m = np.where(keep, np.nansum(np.where(ok, reps, 0.0), axis=1)
                         / np.maximum(ok.sum(axis=1), 1), np.nan)
        lost = [n for n, k in zip(names, keep, strict=True) if not k]
        partial = int((ok.any(axis=1) & ~ok.all(axis=1)).sum())
        if lost or partial:
            frac = len(lost) / len(names)
            self.decide(
                label,
                f"dropped {len(lost)} of {len(names)} design points without a measurable "
                f"response ({', '.join(lost) or 'none'}); {partial} averaged over fewer "
                "replicates",
                "the virtual test returned no value there (NaN) or the run failed; the "
                "analysis uses the rest",
                dropped=lost, fraction=frac,
            )
            if frac > self.study.max_missing or int(keep.sum()) < min_left:
                raise CampaignIncomplete(
                    f"{label}: {len(lost)} of {len(names)} design points have no measurable "
                    f"response (more than design.max_missing = {self.study.max_missing:g}, or "
                    f"fewer than {min_left} left); the virtual test cannot measure these piles"
                    + (f"; failed runs: {self.failures[-1]}" if self.failures else "")
                )
        return m, keep


def _result_of(f) -> dict:
    """A future's result; an exception (the task itself never raises: its worker was lost,
    or the executor shut down) becomes a failed result marked ``lost``."""
    try:
        return dict(f.result())
    except Exception as exc:
        return {"status": "failed", "responses": None, "wall_s": None, "lost": True,
                "error": f"{type(exc).__name__}: {exc}"}


def fmean(a) -> float:
    """Mean of the finite values (NaN if none)."""
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else float("nan")


def pictures(resp: dict) -> list[str]:
    """PNG paths a test's result names (``files.pile_png`` from run_repose, or top level)."""
    found = []
    for d in (resp, resp.get("files") or {}):
        if isinstance(d, dict):
            found += [v for k, v in d.items()
                      if isinstance(v, str) and v.lower().endswith(".png")]
    return found


def jsonable(x):
    """``x`` with numpy scalars and arrays as Python numbers and lists, NaN as None."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
