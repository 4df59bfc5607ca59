"""The study's workflow, run automatically on simulations kept in the store.

Stages (:mod:`demcal.campaign.stages`, one module each; every decision is appended to
the decision log with what, why and the numbers behind it):

1. **Screening.** A Plackett-Burman design per group (piles on the group's plate), the
   group's factors on its first columns, every other coefficient at its middle/bench
   value; main-effects ANOVA; factors with p < alpha are significant. If none is, the
   factor with the largest |effect| is carried on, and the report says so.
2. **Steepest ascent**, group by group in the study's order. Each path runs through the
   current point along the group's significant factors (the others held at their
   current values), each factor moving ``step * b_i / max|b| * h_i`` per step (coded
   coefficient ``b``, half range ``h``), toward the target: ascent when the current
   point simulates below the target, descent otherwise. Steps outside the physical
   range (e in (0, 1], friction >= 0) are dropped. The step whose mean response is
   nearest the target becomes the current point. A factor already moved by an earlier
   group's path is held at that value.
3. **Box-Behnken** (face-centred CCD for 2 factors, 5 levels for 1) on the chosen
   group's significant factors, centred on its best step, +/- ``half_width_steps``
   path steps of the leading factor in each factor's coded units; full quadratic
   surface, then the hierarchically reduced one.
4. **Inverse solve** of the surface for the target: the ridge, the solution nearest
   the bench values (coded), the mean of random solutions; out-of-box answers are
   flagged as extrapolation.
5. **Validation**: the calibrated set simulated ``replicates`` times per plate,
   one-sample t-test, Welch's test against the measurement's mean/SD/n, and TOST.

:class:`Campaign` is the route: it makes the :class:`~demcal.campaign.runner.Runner`
(the store, the executor, the decision log), calls the stages in order, moves the
current point to what each chose, and returns a
:class:`~demcal.campaign.results.CampaignResult`. Runs are simulated through the
executor; seeds follow :func:`~demcal.campaign.runner.run_seed` (stage base + 100000 x
group/plate index + 100 x design point + replicate), so changing the number of
replicates or adding a stage keeps every other run's inputs, and its hash, unchanged.
"""

from __future__ import annotations

import time
from pathlib import Path

from .executors import describe, executor_text
from .presets import apply_preset
from .results import CampaignResult, StudySummary, result_json
from .runner import CampaignIncomplete, Runner, RunSpec
from .schema import Study
from .stages import (
    Point,
    box_behnken,
    final_table,
    inverse_solve,
    screen,
    steepest_ascent,
    validate,
)
from .store import Store, canonical
from .tasks import get_test


class Campaign:
    """One invocation of a study's campaign by the study's route.

    Parameters
    ----------
    study : the validated study (before its preset is applied).
    store : the SQLite store (shared across invocations: the resume point).
    executor : LocalExecutor / DaskExecutor / SerialExecutor.
    preset : preset name (default: the study's).
    out_dir : folder for per-run pictures and progress files.
    stream : where progress goes (``None``: silent).
    progress_interval : seconds between progress lines while runs are in flight.
    invocation : the store's invocation id (recorded with each run it submits).
    """

    method = "pb"

    def __init__(self, study: Study, store: Store, executor, preset: str | None = None,
                 out_dir: str | Path = Path("demcal-out"), stream=None,
                 progress_interval: float = 10.0, invocation: int | None = None):
        self.base_study = study
        self.study, self.preset_obj = apply_preset(study, preset)
        test = get_test(self.study.virtual_test.name)
        test.check_options(self.study.virtual_test.options)  # before any run
        self.runner = Runner(self.study, test, store, executor, Path(out_dir), stream,
                             progress_interval, invocation)

    # what the command line reads of an invocation, whatever happened to it
    n_computed = property(lambda self: self.runner.n_computed)
    n_reused = property(lambda self: self.runner.n_reused)
    n_failed = property(lambda self: self.runner.n_failed)
    n_interrupted = property(lambda self: self.runner.n_interrupted)

    def run(self) -> dict:
        """Run the campaign; the result as the result file holds it."""
        return self.calibrate().to_dict()

    def calibrate(self) -> CampaignResult:
        """Run the campaign: every stage in order."""
        t0 = time.time()
        st = self.study
        self.say_start(f"{st.virtual_test.n_grains} grains, {st.replicates} replicate(s)")
        point = Point.start(st)
        from .responses import note_pb_route

        note_pb_route(self.runner, st)  # the angle only: said when a bulk density is given
        try:
            parts = self.stages(point)
            note_pb_route(self.runner, st, parts["validation"])
        finally:
            self.runner.close()
        return self.result(t0, **parts)

    def stages(self, point: Point) -> dict:
        """The stages of the route, each from the point the earlier ones reached."""
        st, run = self.study, self.runner
        screening = screen(run, point, _planned(st, "screening"))
        paths = {}
        for sa in st.stages.steepest_ascent:
            p = steepest_ascent(run, sa, screening[sa.group], point,
                                _planned(st, "steepest_ascent"))
            point = point.moved(p.chosen, f"steepest ascent {sa.group}")
            paths[sa.group] = p
        bbd = inverse = None
        if st.stages.box_behnken is not None:
            bbd = box_behnken(run, paths[st.stages.box_behnken.group], point,
                              _planned(st, "box_behnken"))
            if bbd is not None:
                inverse = inverse_solve(run, bbd)
                point = point.moved(inverse.chosen, "inverse solve")
        return {"point": point, "screening": screening, "steepest_ascent": paths,
                "box_behnken": bbd, "inverse_solve": inverse,
                "validation": validate(run, point)}

    # ------------------------------------------------------------------ shared by routes
    def say_start(self, what: str) -> None:
        """The invocation's first progress line (``what``: the route's own sizes)."""
        p = self.preset_obj
        self.runner.say(
            f"demcal calibrate{'' if self.method == 'pb' else ' --method ' + self.method}: "
            f"study {self.study.name!r}, preset {p.name} "
            f"({p.label or 'as the study file sets'}), {what}, executor "
            f"{executor_text(describe(self.runner.executor))} x{self.runner.workers}")

    def result(self, t0: float, point: Point, validation: dict, **parts) -> CampaignResult:
        """The invocation's result: what every route records, and the route's ``parts``."""
        run = self.runner
        return CampaignResult(
            study=StudySummary.of(self.study, self.runner.system),
            preset={"name": self.preset_obj.name, "label": self.preset_obj.label,
                    **self.preset_obj.to_dict()},
            engine_version=run.engine_version,
            executor={**describe(run.executor), "workers": run.workers},
            decisions=tuple(run.decisions), validation=validation,
            calibrated=final_table(self.study, point), runs=run.counts(),
            wall_s=time.time() - t0, method=self.method, **parts)


def _planned(study: Study, after: str) -> int:
    """Rough number of runs in the stages after ``after`` (for the time-left estimate)."""
    st = study.stages
    R = study.replicates
    n = {
        "screening": sum(g.runs for g in st.screening) * R,
        "steepest_ascent": sum(s.steps_back + s.steps_forward + 1
                               for s in st.steepest_ascent) * R,
        "box_behnken": (15 if st.box_behnken else 0) * R,
        "validation": st.validation.replicates * len(st.validation.plates),
    }
    order = list(n)
    return sum(n[k] for k in order[order.index(after) + 1:])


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


__all__ = ["Campaign", "CampaignIncomplete", "RunSpec", "canonical", "plan", "result_json"]
