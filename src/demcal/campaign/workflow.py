"""The study's workflow, run automatically on simulations kept in the store.

Stages (each decision is appended to ``result["decisions"]`` with what, why and the
numbers behind it):

1. **Screening.** A Plackett-Burman design per group (piles on the group's plate), the
   group's factors on its first columns, every other coefficient at its middle/bench
   value; main-effects ANOVA; factors with p < alpha are significant. If none is, the
   factor with the largest |effect| is carried on, and the report says so.
2. **Steepest ascent**, group by group in the study's order. Each path runs through the
   current point along the group's significant factors (the others held at their
   current values), each factor moving ``step * b_i / max|b| * h_i`` per step (coded
   coefficient ``b``, half range ``h``), toward the target: ascent when the first-order
   model predicts less than the target at the current point, descent otherwise. Steps
   outside the physical range (e in (0, 1], friction >= 0) are dropped. The step whose
   mean response is nearest the target becomes the current point. A factor already
   moved by an earlier group's path is held at that value.
3. **Box-Behnken** (face-centred CCD for 2 factors, 3 levels for 1) on the chosen
   group's significant factors, centred on its best step, +/- ``half_width_steps``
   path steps of the leading factor in each factor's coded units; full quadratic
   surface, then the hierarchically reduced one.
4. **Inverse solve** of the surface for the target: the ridge, the solution nearest
   the bench values (coded), the mean of random solutions; out-of-box answers are
   flagged as extrapolation.
5. **Validation**: the calibrated set simulated ``replicates`` times per plate,
   one-sample t-test, Welch's test against the measurement's mean/SD/n, and TOST.

Runs are simulated through the executor; a run's seed is ``stage base + 100000 x
group/plate index + 100 x design point + replicate``, so changing the number of
replicates or adding a stage keeps every other run's inputs, and its hash, unchanged.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from demcal.errors import DemcalError

from .presets import apply_preset
from .progress import CampaignProgress
from .schema import PROPERTIES, Study, check_property
from .store import Store, canonical, input_hash
from .tasks import accepts, execute_run, get_test


class CampaignIncomplete(DemcalError):
    """Some runs of a stage failed; they are kept in the store and retried next time."""


@dataclass
class RunSpec:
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


@dataclass
class Campaign:
    """One invocation of a study's campaign.

    Parameters
    ----------
    study : the validated study (before its preset is applied).
    store : the SQLite store (shared across invocations: the resume point).
    executor : LocalExecutor / DaskExecutor / SerialExecutor.
    preset : preset name (default: the study's).
    out_dir : folder for per-run pictures and progress files.
    stream : where progress goes (``None``: silent).
    invocation : the store's invocation id (recorded with each run it submits).
    """

    study: Study
    store: Store
    executor: Any
    preset: str | None = None
    out_dir: Path = Path("demcal-out")
    stream: Any = None
    progress_interval: float = 10.0
    invocation: int | None = None
    decisions: list[dict] = field(default_factory=list)

    def __post_init__(self):
        self.base_study = self.study
        self.study, self.preset_obj = apply_preset(self.study, self.preset)
        self.test = get_test(self.study.virtual_test.name)
        self.test.check_options(self.study.virtual_test.options)  # before any run
        self.engine_version = self.test.engine_version()
        self.out_dir = Path(self.out_dir)
        self.progress = CampaignProgress(
            self.out_dir / "progress", workers=getattr(self.executor, "workers", 1),
            stream=self.stream, interval=self.progress_interval,
        )
        self.n_computed = self.n_reused = self.n_failed = self.n_interrupted = 0
        self.failures: list[str] = []  # per batch with failed runs: "label: reason; ..."
        self.set_by: dict[str, str] = {}  # PAIR.PROPERTY -> stage that chose its value

    # ------------------------------------------------------------------ helpers
    def decide(self, stage: str, what: str, why: str, **numbers) -> None:
        self.decisions.append(
            {"stage": stage, "what": what, "why": why, "numbers": _jsonable(numbers)}
        )
        self.progress.say(f"-> {stage}: {what} ({why})")

    def spec(self, stage: str, point: str, rep: int, seed: int, plate: str,
             params: dict[str, float], picture: bool = False) -> RunSpec:
        vt = self.study.virtual_test
        inputs = {
            "test": vt.name,
            "engine_version": self.engine_version,
            "plate": plate,
            "n_grains": vt.n_grains,
            "seed": int(seed),
            "shear_modulus": vt.shear_modulus,
            "options": vt.options,
            "apparatus": vt.apparatus,
            "pairs": {k: float(v) for k, v in sorted(params.items())},
            "grain": self.study.grain.to_dict(),
            "materials": {k: m.to_dict() for k, m in self.study.materials.items()},
        }
        return RunSpec(stage, point, rep, int(seed), plate, dict(params), inputs,
                       input_hash(inputs), picture)

    def _kwargs(self, s: RunSpec) -> dict:
        vt = self.study.virtual_test
        kw = {"plate": s.plate, "n_grains": vt.n_grains, "seed": s.seed,
              "pairs": dict(s.parameters)}
        if vt.shear_modulus is not None:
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
        live: dict[Any, RunSpec] = {}  # future -> spec, until its result is recorded
        tries: dict[str, list[str]] = {}  # hash -> reasons its workers were lost
        failed = []
        try:
            for s in todo:
                self._submit(s, live)
            pending = dict(live)
            while pending:
                again = {}
                for f in self.executor.as_completed(list(pending)):
                    s = pending[f]
                    res = _result_of(f)
                    if res.get("lost") and not tries.get(s.hash):
                        tries[s.hash] = [res["error"]]
                        self.progress.say(f"   {s.label}: {res['error']}; running it again "
                                          "on another worker")
                        del live[f]
                        again.update(self._submit(s, live))
                        continue
                    if res.get("lost") and tries.get(s.hash):
                        res["error"] = (f"{tries[s.hash][0]}; run again on another worker: "
                                        f"{res['error']}")
                    self._record(s, res, out, failed)
                    del live[f]
                pending = again
        except KeyboardInterrupt:
            for f, s in list(live.items()):  # finished while the signal came: keep them
                if f.done() and not f.cancelled() and f.exception() is None:
                    self._record(s, _result_of(f), out, failed)
                    del live[f]
            self.n_interrupted += self.store.mark_interrupted(
                [s.hash for s in live.values()], "interrupted (SIGINT/SIGTERM) while running")
            raise
        if failed:
            text = "; ".join(f"{s.label}: {(e or '?').splitlines()[0]}" for s, e in failed[:5])
            self.failures.append(text)
            if len(failed) == len(todo) == len(specs):
                raise CampaignIncomplete(
                    f"every run of stage {name} failed (kept in the store with their error "
                    f"text; run the command again to retry them): {text}")
            self.decide(
                name, f"{len(failed)} run(s) failed; their design points count as missing",
                "kept in the store with their error text, computed again by the next "
                f"invocation: {text}", failed=[s.label for s, _ in failed])
        return [out.get(s.hash, {}) for s in specs]

    def _submit(self, s: RunSpec, live: dict) -> dict:
        self.store.mark_running(
            s.hash, stage=s.stage, design_point=s.design_point, replicate=s.replicate,
            seed=s.seed, test=self.test.name, plate=s.plate, parameters=s.parameters,
            inputs=s.inputs, engine_version=self.engine_version, invocation=self.invocation,
        )
        run_dir = str(self.out_dir / "runs" / s.hash[:16]) if s.picture else None
        f = self.executor.submit(
            execute_run, self.test.fn, self._kwargs(s), self.progress.path_for(s.hash),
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
        else:
            self.n_failed += 1
            failed.append((s, res.get("error")))

    def y(self, responses: list[dict]) -> np.ndarray:
        """Responses as floats; NaN where the test could not measure one."""
        key = self.study.target.response
        return np.array([np.nan if r.get(key) is None else float(r[key]) for r in responses])

    def means(self, label: str, reps: np.ndarray, names: list[str], min_left: int) -> tuple:
        """Mean of the finite replicates per design point, and the points kept.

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

    # ------------------------------------------------------------------ planning
    def _planned(self, after: str) -> int:
        """Rough number of runs in the stages after ``after`` (for the time-left estimate)."""
        st = self.study.stages
        R = self.study.replicates
        n = {
            "screening": sum(g.runs for g in st.screening) * R,
            "steepest_ascent": sum(s.steps_back + s.steps_forward + 1
                                   for s in st.steepest_ascent) * R,
            "box_behnken": (15 if st.box_behnken else 0) * R,
            "validation": st.validation.replicates * len(st.validation.plates),
        }
        order = list(n)
        return sum(n[k] for k in order[order.index(after) + 1:])

    # ------------------------------------------------------------------ stages
    def run(self) -> dict:
        t0 = time.time()
        st = self.study
        self.progress.say(
            f"demcal calibrate: study {st.name!r}, preset {self.preset_obj.name} "
            f"({self.preset_obj.label or 'as the study file sets'}), "
            f"{st.virtual_test.n_grains} grains, {st.replicates} replicate(s), "
            f"executor {getattr(self.executor, 'name', '?')} x{self.progress.workers}"
        )
        current = st.bench_parameters()
        for f in st.factors:
            current[f.key] = f.middle
        self.start_point = dict(current)
        try:
            screening = self.stage_screening(current)
            paths = {}
            for sa in st.stages.steepest_ascent:
                paths[sa.group] = self.stage_steepest(sa, screening[sa.group], current)
            bbd = None
            inverse = None
            if st.stages.box_behnken is not None:
                bbd = self.stage_box_behnken(paths[st.stages.box_behnken.group], current)
                if bbd is not None:
                    inverse = self.stage_inverse(bbd, current)
            validation = self.stage_validation(current)
        finally:
            self.progress.close()
        return {
            "study": {"name": st.name, "title": st.title, "particle": st.particle,
                      "target": st.target.to_dict(), "alpha": st.alpha,
                      "replicates": st.replicates, "virtual_test": st.virtual_test.to_dict(),
                      "factors": [f.to_dict() for f in st.factors],
                      "materials": {k: m.to_dict() for k, m in st.materials.items()},
                      "bench": {k: b.to_dict() for k, b in st.bench.items()}},
            "preset": {"name": self.preset_obj.name, "label": self.preset_obj.label,
                       **self.preset_obj.to_dict()},
            "engine_version": self.engine_version,
            "executor": {"name": getattr(self.executor, "name", "?"),
                         "workers": self.progress.workers},
            "decisions": self.decisions,
            "screening": screening,
            "steepest_ascent": paths,
            "box_behnken": bbd,
            "inverse_solve": inverse,
            "validation": validation,
            "calibrated": self.final_table(current),
            "runs": {"computed": self.n_computed, "reused": self.n_reused,
                     "failed": self.n_failed, "total": self.n_computed + self.n_reused},
            "wall_s": time.time() - t0,
        }

    def stage_screening(self, current: dict[str, float]) -> dict:
        from demcal.analysis import screening_anova
        from demcal.doe import plackett_burman, to_natural

        st = self.study
        R = st.replicates
        specs, plan = [], {}
        for gi, g in enumerate(st.stages.screening):
            facs = [st.factor(i) for i in g.factors]
            D = plackett_burman(g.runs)[:, : len(facs)]
            X = to_natural(D, [f.low for f in facs], [f.high for f in facs])
            idx = []
            for j, row in enumerate(X):
                params = dict(current)
                params.update({f.key: float(v) for f, v in zip(facs, row, strict=True)})
                for r in range(R):
                    seed = st.seeds.screening + 100000 * gi + 100 * j + r
                    idx.append(len(specs))
                    specs.append(self.spec(f"screening-{g.group}", f"pb{j + 1}", r, seed,
                                           g.plate, params))
            plan[g.group] = (facs, D, X, idx)
        resp = self.run_batch("screening", specs, self._planned("screening"))
        yall = self.y(resp)
        out = {}
        for g in st.stages.screening:
            facs, D, X, idx = plan[g.group]
            reps = yall[idx].reshape(len(D), R)
            names = [f.id for f in facs]
            y, keep = self.means(f"screening {g.group}", reps,
                                 [f"pb{j + 1}" for j in range(len(D))], len(facs) + 2)
            sr = screening_anova(D[keep], y[keep], names)
            sig = sr.significant(st.alpha)
            tab = sr.table
            if sig:
                self.decide(
                    f"screening {g.group}", f"significant factors: {', '.join(sig)}",
                    f"p < alpha = {st.alpha:g} in the main-effects ANOVA",
                    p={n: float(tab.loc[n, 'p']) for n in names},
                    effect={n: float(tab.loc[n, 'effect']) for n in names},
                )
                reason = "significant"
            else:
                best = str(tab["effect"].abs().idxmax())
                sig = [best]
                self.decide(
                    f"screening {g.group}",
                    f"no factor significant; carrying on with {best} (largest |effect|)",
                    f"every p >= alpha = {st.alpha:g}; the steepest ascent needs a direction, "
                    f"and the largest effect is the best available one",
                    p={n: float(tab.loc[n, 'p']) for n in names},
                    effect={n: float(tab.loc[n, 'effect']) for n in names},
                )
                reason = "fallback: largest |effect|"
            out[g.group] = {
                "plate": g.plate,
                "factors": names,
                "keys": [f.key for f in facs],
                "coded": D.tolist(),
                "natural": X.tolist(),
                "replicates": reps.tolist(),
                "response": y.tolist(),
                "anova": sr.to_dict(),
                "significant": sig,
                "selection": reason,
                "hashes": [specs[i].hash for i in idx],
            }
        return out

    def _physical(self, key: str, v: float) -> bool:
        prop = key.rsplit(".", 1)[1]
        try:
            check_property(key, prop, v)
        except DemcalError:
            return False
        return True

    def stage_steepest(self, sa, scr: dict, current: dict[str, float]) -> dict:
        from demcal.doe import select_step, steepest_ascent_path

        st = self.study
        g = st.group(sa.group)
        gi = [x.group for x in st.stages.screening].index(sa.group)
        label = f"steepest ascent {sa.group}"
        anova = {f["factor"]: f for f in scr["anova"]["factors"]}
        facs = [st.factor(i) for i in g.factors]
        held = [i for i in scr["significant"] if self.set_by.get(st.factor(i).key)]
        move = [i for i in scr["significant"] if i not in held]
        if held:
            self.decide(label, f"holding {', '.join(held)} at the values an earlier path chose",
                        "a factor is moved by the first path that finds it significant",
                        held={i: current[st.factor(i).key] for i in held})
        if not move and scr.get("selection", "").startswith("fallback"):
            # nothing was significant and the fallback factor is already set by an earlier
            # path: the next-largest effect among the group's free factors gives this
            # group's own path a direction (else its Box-Behnken would have nothing to fit)
            free = [i for i in g.factors if not self.set_by.get(st.factor(i).key)]
            if free:
                nxt = max(free, key=lambda i: abs(anova[i]["effect"]))
                move = [nxt]
                self.decide(label, f"carrying on with {nxt} instead (largest |effect| among "
                            "the factors no earlier path set)",
                            "no factor was significant and the fallback factor is already set",
                            effect={i: anova[i]["effect"] for i in free})
        if not move:
            self.decide(label, "no path walked", "every significant factor is already set")
            return {"group": sa.group, "factors": [], "steps": [], "best": None}
        # first-order prediction at the current point, from all of the group's factors
        coded_now = {f.id: (current[f.key] - f.middle) / f.half_range for f in facs}
        pred = scr["anova"]["intercept"] + sum(anova[i]["coef"] * coded_now[i] for i in anova)
        mf = [st.factor(i) for i in move]
        coefs = np.array([anova[i]["coef"] for i in move])
        center = np.array([current[f.key] for f in mf])
        halfr = np.array([f.half_range for f in mf])
        R = st.replicates
        tgt = st.target.mean
        hashes: list[str] = []

        def simulate(pts):
            """pts: [step index k, values, responses]; a step's seeds follow from k alone."""
            specs = []
            for k, vals, _ in pts:
                params = {**current, **vals}
                for r in range(R):
                    seed = st.seeds.steepest_ascent + 100000 * gi + 100 * (k + 50) + r
                    specs.append(self.spec(f"steepest-{sa.group}", f"step{k:+d}", r, seed,
                                           g.plate, params))
            hashes.extend(s.hash for s in specs)
            y = self.y(self.run_batch(label, specs, self._planned("steepest_ascent")))
            for p, row in zip(pts, y.reshape(-1, R), strict=True):
                p[2] = row

        # the current point first: its simulated response decides the direction (a
        # Plackett-Burman design has no centre point, so its mean is not the centre's
        # response when the surface is curved, nor once other groups moved factors)
        p0 = [0, {f.key: float(c) for f, c in zip(mf, center, strict=True)}, None]
        simulate([p0])
        y0 = _fmean(p0[2])
        if not np.isfinite(y0):
            raise CampaignIncomplete(f"{label}: the current point has no measurable response, "
                                     "so the path has no direction")
        sign = 1 if y0 < tgt else -1
        n = sa.steps_back + sa.steps_forward + 1
        path = steepest_ascent_path(coefs, center, halfr, n, sign=sign, rate=sa.step,
                                    start=-sa.steps_back, names=move)
        delta = sign * sa.step * coefs / np.max(np.abs(coefs)) * halfr
        self.decide(
            label,
            f"{'ascent' if sign > 0 else 'descent'} along {', '.join(move)} from the current "
            f"point, {n} steps ({sa.steps_back} back, {sa.steps_forward} forward)",
            f"the current point simulates to {y0:.3f}, {'below' if sign > 0 else 'above'} the "
            f"target {tgt:g} (the first-order model predicted {pred:.3f}); each factor moves "
            f"in proportion to its coefficient",
            simulated_at_start=y0, predicted_at_start=pred,
            coef={i: float(c) for i, c in zip(move, coefs, strict=True)},
            step={f.key: float(d) for f, d in zip(mf, delta, strict=True)},
        )
        others, dropped = [], []
        for _, row in path.iterrows():
            if int(row["step"]) == 0:
                continue
            vals = {f.key: float(row[f.id]) for f in mf}
            bad = [k for k, v in vals.items() if not self._physical(k, v)]
            if bad:
                dropped.append({"step": int(row["step"]), "outside": bad})
                continue
            others.append([int(row["step"]), vals, None])
        if dropped:
            self.decide(label, f"dropped {len(dropped)} step(s) outside the physical range",
                        "restitution must stay in (0, 1] and friction >= 0", dropped=dropped)
        if others:
            simulate(others)
        points = sorted([p0, *others], key=lambda p: p[0])
        extra = 0
        while True:
            means = np.array([_fmean(p[2]) for p in points])
            fin = np.flatnonzero(np.isfinite(means))
            b = int(fin[select_step(means[fin], tgt)])
            if len(points) < 2 or extra >= sa.max_extra_steps or 0 < b < len(points) - 1:
                break
            nb, way = (b - 1, 1) if b == len(points) - 1 else (1, -1)
            if np.sign(means[b] - tgt) != np.sign(means[nb] - tgt):
                break  # the target lies between the end and its neighbour
            k = points[b][0] + way
            c0 = center + k * delta
            vals = {f.key: float(v) for f, v in zip(mf, c0, strict=True)}
            if not all(self._physical(key, v) for key, v in vals.items()):
                self.decide(label, "path not extended", "the next step leaves the physical range")
                break
            self.decide(
                label, f"extending the path to step {k:+d}",
                f"the best step ({points[b][0]:+d}, mean {means[b]:.3f}) is an end of the path "
                f"and the target {tgt:g} is not bracketed there",
            )
            extra += 1
            new = [k, vals, None]
            simulate([new])
            points = sorted([*points, new], key=lambda p: p[0])
        best_step, best_vals = points[b][0], points[b][1]
        current.update(best_vals)
        for k in best_vals:
            self.set_by[k] = label
        at_end = False
        if len(points) > 1 and b in (0, len(points) - 1):
            nb = b - 1 if b == len(points) - 1 else 1
            at_end = np.sign(means[b] - tgt) == np.sign(means[nb] - tgt)
        self.decide(
            label,
            f"best step {best_step:+d}: "
            + ", ".join(f"{k} = {v:.4g}" for k, v in best_vals.items()),
            f"its mean response {means[b]:.3f} is the nearest to the target "
            f"{tgt:g} (|deviation| {abs(means[b] - tgt):.3f})"
            + ("; it is an end of the path and the target is not bracketed: it may lie "
               "beyond" if at_end
               else ""),
            means=means.tolist(), best=best_step,
        )
        return {
            "group": sa.group, "plate": g.plate, "factors": move,
            "keys": [f.key for f in mf], "direction": sign, "rate": sa.step,
            "delta": delta.tolist(), "predicted_at_start": pred, "simulated_at_start": y0,
            "steps": [{"step": p[0], "values": p[1], "replicates": p[2].tolist(),
                       "mean": _fmean(p[2])} for p in points],
            "best": best_step, "best_index": b, "dropped": dropped, "extra_steps": extra,
            "hashes": hashes,
        }

    def stage_box_behnken(self, path: dict, current: dict[str, float]) -> dict | None:
        from demcal.analysis import ResponseSurface
        from demcal.doe import box_behnken, central_composite, to_natural

        st = self.study
        bb = st.stages.box_behnken
        g = st.group(bb.group)
        label = f"box-behnken {bb.group}"
        scr_sig = [i for i in g.factors if i in (path.get("factors") or [])]
        if not scr_sig:
            self.decide(label, "skipped", "the group's path moved no factor; nothing to model")
            return None
        if len(scr_sig) > 7:  # Box-Behnken designs exist for 3-7 factors
            coef = dict(zip(path["factors"], np.abs(path["delta"]) / [
                st.factor(i).half_range for i in path["factors"]], strict=True))
            keep = sorted(scr_sig, key=lambda i: -coef[i])[:7]
            self.decide(label, f"modelling the 7 strongest of {len(scr_sig)} factors: "
                        f"{', '.join(keep)}", "Box-Behnken designs exist for 3 to 7 factors; "
                        "the others stay at their best path step")
            scr_sig = [i for i in scr_sig if i in keep]
        facs = [st.factor(i) for i in scr_sig]
        k = len(facs)
        hw = np.array([bb.half_width_steps * path["rate"] * f.half_range for f in facs])
        centre = np.array([current[f.key] for f in facs])
        lo, hi = centre - hw, centre + hw
        for j, f in enumerate(facs):  # keep the box physical: shift it, do not shrink it
            if f.property == "restitution" and hi[j] > 1.0:
                lo[j], hi[j] = lo[j] - (hi[j] - 1.0), 1.0
            if lo[j] < 0.0:
                lo[j], hi[j] = 1e-6, hi[j] - lo[j] + 1e-6
        if k >= 3:
            D = box_behnken(k, center_points=bb.center_points)
            kind = f"Box-Behnken, {k} factors, {bb.center_points} centre points"
        elif k == 2:
            D = central_composite(2, center_points=bb.center_points, alpha="face")
            kind = f"face-centred central composite (a Box-Behnken needs 3 factors), " \
                   f"{bb.center_points} centre points"
        else:
            D = np.array([[-1.0], [1.0]] + [[0.0]] * max(bb.center_points, 1) + [[-0.5], [0.5]])
            kind = "5-level one-factor design (a Box-Behnken needs 3 factors)"
        X = to_natural(D, lo, hi)
        self.decide(
            label, f"{kind}: {len(D)} runs on {', '.join(scr_sig)}",
            f"centred on the best path step, +/- {bb.half_width_steps:g} x the path's step "
            f"of the leading factor (in each factor's coded units)",
            centre={f.key: float(c) for f, c in zip(facs, centre, strict=True)},
            low={f.key: float(v) for f, v in zip(facs, lo, strict=True)},
            high={f.key: float(v) for f, v in zip(facs, hi, strict=True)},
        )
        R = st.replicates
        gi = [x.group for x in st.stages.screening].index(bb.group)
        specs = []
        for j, row in enumerate(X):
            params = {**current, **{f.key: float(v) for f, v in zip(facs, row, strict=True)}}
            for r in range(R):
                seed = st.seeds.box_behnken + 100000 * gi + 100 * j + r
                specs.append(self.spec(f"bbd-{bb.group}", f"bbd{j + 1}", r, seed, g.plate,
                                       params))
        y = self.y(self.run_batch(label, specs, self._planned("box_behnken"))).reshape(-1, R)
        names = [f.id for f in facs]
        n_terms = 1 + 2 * k + k * (k - 1) // 2
        ym, keep = self.means(label, y, [f"bbd{j + 1}" for j in range(len(D))], n_terms + 1)
        full = ResponseSurface(model="quadratic").fit(D[keep], ym[keep], names)
        reduced = full.reduce(st.alpha)
        use, why = (reduced, "reduced by hierarchical backward elimination at alpha") \
            if bb.model == "reduced" else (full, "the study file asks for the full model")
        if len(use.terms_) <= 1:
            use, why = full, "the reduced model kept no factor term; the full model is used"
        self.decide(
            label,
            f"surface for the inverse solve: {'reduced' if use is reduced else 'full'} "
            f"({len(use.terms_) - 1} terms): {use.equation()}",
            why + f"; full model R2 = {full.r2_:.3f}, adj R2 = {full.adj_r2_:.3f}, p = "
            f"{full.p_:.3g}",
            full_r2=full.r2_, full_adj_r2=full.adj_r2_, full_p=full.p_,
            reduced_terms=list(reduced.terms_["term"]),
        )
        return {
            "group": bb.group, "plate": g.plate, "factors": names,
            "keys": [f.key for f in facs], "kind": kind, "low": lo.tolist(),
            "high": hi.tolist(), "centre": centre.tolist(), "coded": D.tolist(),
            "natural": X.tolist(), "replicates": y.tolist(), "response": ym.tolist(),
            "full": full.to_dict(), "reduced": reduced.to_dict(),
            "used": "reduced" if use is reduced else "full",
            "used_terms": list(use.terms_["term"][1:]),
            "hashes": [s.hash for s in specs],
            "_surface": use,
        }

    def stage_inverse(self, bbd: dict, current: dict[str, float]) -> dict:
        from demcal.analysis import inverse_solve
        from demcal.doe import to_coded, to_natural

        st = self.study
        inv_cfg = st.stages.inverse_solve
        surface = bbd.pop("_surface")
        lo, hi = np.array(bbd["low"]), np.array(bbd["high"])
        bench = st.bench_parameters()
        ref = to_coded(np.array([bench[k] for k in bbd["keys"]]), lo, hi)
        inv = inverse_solve(surface, st.target.mean, bounds=(-1, 1), reference=ref,
                            n_random=inv_cfg.n_random, random_state=st.seeds.inverse_solve)
        label = "inverse solve"
        choice = inv_cfg.choice
        if inv.extrapolated_ or (inv.nearest_ is None and inv.mean_random_ is None):
            grid = np.random.default_rng(st.seeds.inverse_solve).uniform(
                -1, 1, (20000, len(lo)))
            x = grid[np.argmin(np.abs(surface.predict(grid) - st.target.mean))]
            why = (f"the target is not reachable inside the design box (reachable "
                   f"{inv.reachable_range_[0]:.3f} to {inv.reachable_range_[1]:.3f}); rather "
                   "than extrapolate the surface, the point of the box whose prediction is "
                   "nearest the target is used")
        elif choice == "nearest" and inv.nearest_ is not None:
            x = np.asarray(inv.nearest_)
            why = "the solution of surface = target nearest the bench values (coded distance)"
        else:
            x = np.asarray(inv.mean_random_)
            why = (f"the mean of {len(inv.random_)} random solutions (the study's method)"
                   if choice == "mean_random" else "no nearest solution; mean of random ones")
        nat = to_natural(x, lo, hi)
        vals = {}
        for key, v in zip(bbd["keys"], np.atleast_1d(nat), strict=True):
            v = float(v)
            if not self._physical(key, v):
                v = max(v, 1e-6) if not key.endswith("restitution") else min(max(v, 1e-6), 1.0)
            vals[key] = v
        current.update(vals)
        for k in vals:
            self.set_by[k] = label
        pred = float(surface.predict(np.atleast_2d(x))[0])
        self.decide(
            label, ", ".join(f"{k} = {v:.4g}" for k, v in vals.items()),
            why,
            predicted=pred, coded=x.tolist(), extrapolated=bool(inv.extrapolated_),
            extrapolated_solution=None if not inv.extrapolated_ or inv.nearest_ is None
            else np.asarray(inv.nearest_).tolist(),
            reachable_range=list(inv.reachable_range_),
        )
        d = inv.to_dict()
        nat_mean = None if inv.mean_random_ is None else to_natural(inv.mean_random_, lo, hi)
        nat_near = None if inv.nearest_ is None else to_natural(inv.nearest_, lo, hi)
        d.update(
            choice=choice, chosen_coded=x.tolist(), chosen=vals, predicted=pred,
            nearest_natural=None if nat_near is None else dict(
                zip(bbd["keys"], map(float, np.atleast_1d(nat_near)), strict=True)),
            mean_random_natural=None if nat_mean is None else dict(
                zip(bbd["keys"], map(float, np.atleast_1d(nat_mean)), strict=True)),
            ridge=np.asarray(inv.ridge_)[:400].tolist(),
            keys=bbd["keys"],
        )
        return d

    def stage_validation(self, current: dict[str, float]) -> dict:
        from demcal.analysis import compare_to_measurement

        st = self.study
        v = st.stages.validation
        specs = []
        for pi, plate in enumerate(v.plates):
            for r in range(v.replicates):
                seed = st.seeds.validation + 100000 * pi + r
                specs.append(self.spec(f"validation-{plate}", "calibrated", r, seed, plate,
                                       dict(current), picture=True))
        resp = self.run_batch("validation", specs, 0)
        yall = self.y(resp).reshape(len(v.plates), v.replicates)
        out = {}
        for pi, plate in enumerate(v.plates):
            y = {pi: yall[pi][np.isfinite(yall[pi])]}
            if len(y[pi]) < v.replicates:
                self.decide(f"validation {plate}",
                            f"dropped {v.replicates - len(y[pi])} replicate(s) without a "
                            "measurable response", "the virtual test returned no value (NaN)")
            if len(y[pi]) < 2:
                raise CampaignIncomplete(f"validation {plate}: fewer than 2 measurable "
                                         "replicates; no test is possible")
            cmp = compare_to_measurement(y[pi], st.target.mean, st.target.sd, st.target.n,
                                         margin=v.equivalence_margin, alpha=st.alpha)
            pictures = [p for r in resp[pi * v.replicates:(pi + 1) * v.replicates]
                        for p in _pictures(r)]
            out[plate] = {**cmp, "pictures": pictures,
                          "responses": resp[pi * v.replicates:(pi + 1) * v.replicates],
                          "hashes": [s.hash for s in specs[pi * v.replicates:
                                                           (pi + 1) * v.replicates]]}
            self.decide(f"validation {plate}",
                        f"mean {np.mean(y[pi]):.3f} (n = {len(y[pi])}) vs measured "
                        f"{st.target.mean:g} +/- {st.target.sd:g}", cmp["verdict"],
                        sample=y[pi].tolist())
        return out

    def final_table(self, current: dict[str, float]) -> list[dict]:
        st = self.study
        bench = st.bench_parameters()
        rows = []
        for pair in st.bench:
            row: dict[str, Any] = {"pair": pair}
            for prop in PROPERTIES:
                k = f"{pair}.{prop}"
                row[prop] = float(current[k])
                row[f"{prop}_bench"] = float(bench[k])
                src = self.set_by.get(k)
                if src is None:
                    is_factor = any(f.key == k for f in st.factors)
                    src = "factor middle level (not significant)" if is_factor else "bench"
                row[f"{prop}_source"] = src
            rows.append(row)
        return rows


def _result_of(f) -> dict:
    """A future's result; an exception (the task itself never raises: its worker was lost,
    or the executor shut down) becomes a failed result marked ``lost``."""
    try:
        return dict(f.result())
    except Exception as exc:
        return {"status": "failed", "responses": None, "wall_s": None, "lost": True,
                "error": f"{type(exc).__name__}: {exc}"}


def _fmean(a) -> float:
    """Mean of the finite values (NaN if none)."""
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else float("nan")


def plan(study: Study, preset: str | None = None) -> dict:
    """Simulations each stage will need (upper bounds where they depend on results).

    The Box-Behnken count assumes 3 significant factors (12 edge points + centres).
    """
    s, p = apply_preset(study, preset)
    st, R = s.stages, s.replicates
    rows = [{"stage": f"screening {g.group}", "runs": g.runs * R} for g in st.screening]
    rows += [{"stage": f"steepest ascent {x.group}",
              "runs": (x.steps_back + x.steps_forward + 1 + x.max_extra_steps) * R}
             for x in st.steepest_ascent]
    if st.box_behnken is not None:
        rows.append({"stage": f"box-behnken {st.box_behnken.group} (3 factors)",
                     "runs": (12 + st.box_behnken.center_points) * R})
    rows.append({"stage": "validation",
                 "runs": st.validation.replicates * len(st.validation.plates)})
    return {"study": s.name, "preset": p.name, "n_grains": s.virtual_test.n_grains,
            "replicates": R, "stages": rows, "total": sum(r["runs"] for r in rows)}


def _pictures(resp: dict) -> list[str]:
    """PNG paths a test's result names (``files.pile_png`` from run_repose, or top level)."""
    found = []
    for d in (resp, resp.get("files") or {}):
        if isinstance(d, dict):
            found += [v for k, v in d.items()
                      if isinstance(v, str) and v.lower().endswith(".png")]
    return found


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def result_json(result: dict) -> str:
    """The campaign result as JSON text (NaN -> null)."""
    import json

    return json.dumps(_jsonable({k: v for k, v in result.items()}), indent=1)


__all__ = ["Campaign", "CampaignIncomplete", "RunSpec", "canonical", "plan", "result_json"]
