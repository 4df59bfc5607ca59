"""``demcal calibrate``: run a calibration campaign from a study file.

    demcal calibrate [STUDY.toml] [--method pb|bayes] [--store FILE.sqlite] [--workers N]
                     [--executor local|serial|dask|gpu] [--gpu-backend cuda|cpu]
                     [--scheduler ADDR|local] [--preset quick|faithful] [--out DIR] [--json]

Without STUDY the shipped wheat 2025 study runs. ``--method pb`` (the default) is the
study's Plackett-Burman route; ``--method bayes`` the sequential Bayesian one
(:mod:`demcal.campaign.bayes`), on the same store: without ``--out`` it writes to
``demcal-out/STUDY-PRESET/bayes`` and keeps its runs in the PB route's default store,
so that the two share runs and each report compares them. The study is validated, and
the output folder and the store checked (writable, room, no other campaign on the store), before
any simulation. Every simulation is kept in the SQLite store as it finishes; running the
same command again resumes (finished runs are reused, failed and interrupted ones are
computed again), whatever the executor: ``--executor gpu`` runs a stage's simulations
together as one batch (:class:`demcal.campaign.executors.BatchExecutor`) on the same
store with the same hashes. SIGINT, SIGTERM and SIGHUP stop the campaign cleanly (exit status 128 +
the signal's number) and say how to resume. Progress goes to stderr; ``--json`` prints
the final parameter table and the validation result as one JSON object on stdout.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path


def build_parser() -> argparse.ArgumentParser:
    from demcal.campaign.executors import DEFAULT_WIDTH, EXECUTORS, GPU_BACKENDS

    p = argparse.ArgumentParser(
        prog="demcal calibrate",
        description="Run a study's calibration campaign (screening, steepest ascent, "
        "Box-Behnken, inverse solve, validation) on simulations kept in SQLite.",
    )
    p.add_argument("study", nargs="?", help="study file (TOML); default: the shipped "
                   "wheat 2025 study")
    p.add_argument("--method", choices=("pb", "bayes"), default="pb",
                   help="pb: Plackett-Burman, steepest ascent, Box-Behnken (the study's "
                   "route, default); bayes: sequential Bayesian calibration in at most "
                   "[bayes] max_simulations runs")
    p.add_argument("--store", help="SQLite store (default: OUT/campaign.sqlite; --method "
                   "bayes without --out: the PB route's default store)")
    p.add_argument("--workers", type=int, default=None,
                   help="simultaneous simulations (default: number of cores; 0 = serial, "
                   "in this process; with --executor gpu: the batch width, default "
                   f"{DEFAULT_WIDTH})")
    p.add_argument("--scheduler", help="Dask scheduler address, or 'local' for a local "
                   "Dask cluster (default: local processes)")
    p.add_argument("--executor", choices=EXECUTORS, default=None,
                   help="where the simulations run: local processes, serial (this "
                   "process), dask (--scheduler, default a local cluster), gpu (the runs "
                   "of a stage advanced together as one batch, demcal.dem.batch); "
                   "default: the study file's [run] executor, else local (or dask with "
                   "--scheduler, serial with --workers 0)")
    p.add_argument("--gpu-backend", choices=GPU_BACKENDS, default=None,
                   help="with --executor gpu: cuda (an NVIDIA GPU, numba-cuda; default) or "
                   "cpu (the same batched phases on the CPU, serially: a reference for "
                   "testing the batched path, slow); default: the study file's [run] "
                   "gpu_backend, else cuda")
    p.add_argument("--preset", help="faithful (the study-sized campaign) or quick "
                   "(a demonstration in under 30 minutes on 2 cores); default: the study's")
    p.add_argument("--out", help="output folder (default: demcal-out/STUDY-PRESET)")
    p.add_argument("--json", action="store_true", help="print the final table and the "
                   "validation result as JSON on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--progress-every", type=float, default=10.0, metavar="S",
                   help="seconds between progress lines while runs are in flight")
    p.add_argument("--extend-ranges", action="store_true",
                   help="when the best point sits at the edge of a factor range with the "
                   "target beyond it, widen that range toward where the fitted model "
                   "predicts the target, up to the property's physical limit, within the "
                   "same simulation budget (the study file's [reach] extend_ranges)")
    p.add_argument("--plan", action="store_true", help="print the simulations each stage "
                   "needs and the projected wall time, and run nothing")
    p.add_argument("--per-run", type=float, metavar="S", help="with --plan: wall seconds "
                   "of one simulation (default: the mean of the store's finished runs)")
    return p


def _plan(study, args) -> int:
    from demcal.campaign.executors import DEFAULT_WIDTH, default_workers
    from demcal.campaign.workflow import plan

    workers = args.workers or (DEFAULT_WIDTH if args.executor_choice[0] == "gpu"
                               else default_workers())
    if args.method == "bayes":
        from demcal.campaign.bayes import plan

        pl = plan(study, args.preset, workers)
    else:
        pl = plan(study, args.preset)
        from demcal.campaign.presets import apply_preset
        from demcal.campaign.reach import confirmation_size, confirmation_warning

        s, _ = apply_preset(study, args.preset)
        v = s.stages.validation
        # the PB route has no simulation budget to size its validation against: the
        # study's count is kept (the study states it) and the plan says what it can show
        conf = confirmation_size(s, [v.equivalence_margin], 0, len(v.plates), None)
        conf = {**conf, "replicates": v.replicates,
                "fits": conf["needed"] is None or conf["needed"] <= v.replicates}
        warn = confirmation_warning(conf, [v.equivalence_margin], 0, len(v.plates), None,
                                    "validation (stages.validation.replicates)")
        pl["confirmation"], pl["warnings"] = conf, [warn] if warn else []
    per = args.per_run
    if per is None and args.store and Path(args.store).exists():
        from demcal.campaign.store import Store

        walls = Store(args.store).done_wall_times()
        per = sum(walls) / len(walls) if walls else None
    pl["workers"] = workers
    pl["per_run_s"] = per
    pl["projected_s"] = None if per is None else pl["total"] * per / workers
    if args.json:
        print(json.dumps(pl, indent=1))
        return 0
    print(f"study {pl['study']}, preset {pl['preset']}: {pl['n_grains']} grains, "
          f"{pl['replicates']} replicate(s) per design point")
    for r in pl["stages"]:
        print(f"  {r['stage']:<40} {r['runs']:>5} runs (at most)")
    print(f"  {'total':<40} {pl['total']:>5} runs")
    for w in pl.get("warnings") or []:
        print(f"warning: {w}")
    if per is not None:
        print(f"projected: {pl['total']} x {per:.0f} s / {workers} workers = "
              f"{pl['projected_s'] / 3600:.2f} h")
    return 0


def main(argv: list[str]) -> int:
    args = build_parser().parse_args(argv)
    from demcal.campaign.presets import apply_preset
    from demcal.campaign.schema import load_study
    from demcal.errors import InputError

    study = load_study(args.study)  # validated before anything runs
    if args.extend_ranges:
        from demcal.campaign.schema import ReachSettings

        study = study.with_changes(reach=ReachSettings(
            extend_ranges=True, limits=dict(study.reach.limits) if study.reach else {}))
    from demcal.campaign.executors import check_executor
    from demcal.campaign.schema.run import executor_choice

    # the command line's executor, else the study file's [run]; named where it came from
    args.executor_choice = executor_choice(study.run, args.executor, args.gpu_backend)
    if args.plan:
        return _plan(study, args)
    if args.workers is not None and args.workers < 0:
        raise InputError("--workers", "must be >= 0")
    ex, gb, ex_where, gb_where = args.executor_choice
    # before any run: an executor that cannot run here (no GPU for cuda) stops now
    check_executor(ex, args.workers, args.scheduler, gb, ex_where, gb_where)
    run_study, preset = apply_preset(study, args.preset)
    from demcal.campaign.tasks import get_test

    get_test(run_study.virtual_test.name).check_options(
        run_study.virtual_test.options,
        f"virtual_test.options (with preset {preset.name})")
    base = Path(args.out or f"demcal-out/{study.name}-{preset.name}")
    out = base / "bayes" if args.method == "bayes" and not args.out else base
    store_path = Path(args.store) if args.store else base / "campaign.sqlite"
    command = shlex.join(["demcal", "calibrate", *argv])
    if args.method == "bayes":
        from demcal.campaign.bayes import resolve

        resolve(run_study)  # its settings are checked before anything runs

    from demcal.campaign.files import check_writable

    # before any simulation: both folders writable with room, the store ours alone
    check_writable(out, "--out")
    if store_path.parent.absolute() != out.absolute():
        check_writable(store_path.parent, "--store")
    from demcal.campaign.store import Store

    store = Store(store_path)
    try:
        store.lock(command)
    except BaseException:
        store.close()
        raise
    stream = None if args.quiet else sys.stderr
    say = (lambda text: print(text, file=stream, flush=True)) if stream else (lambda t: None)
    if store.migrated_from is not None:
        say(f"demcal calibrate: store {store_path} migrated from schema "
            f"{store.migrated_from} to {store.schema_version()} (every run kept)")
    if store.recovered:
        say(f"demcal calibrate: {store.recovered} run(s) left running by an earlier "
            "campaign that was killed are marked interrupted and will be computed again")
    out.mkdir(parents=True, exist_ok=True)
    return _run(args, study, preset, out, store, store_path, command, stream)


def _run(args, study, preset, out, store, store_path, command, stream) -> int:
    from demcal.campaign.executors import make_executor
    from demcal.campaign.exports import summary, write_exports
    from demcal.campaign.files import reason
    from demcal.campaign.lifecycle import (
        Interrupted,
        deferred_signals,
        stop_signals,
    )
    from demcal.campaign.report import write_report
    from demcal.campaign.store import StoreError
    from demcal.campaign.workflow import Campaign, CampaignIncomplete, result_json
    from demcal.errors import InputError

    if args.method == "bayes":
        from demcal.campaign.bayes import BayesCampaign as Campaign
    status = "failed"
    result = None
    camp = None
    executor = None
    try:
        with stop_signals():
            ex, gb, ex_where, gb_where = args.executor_choice
            executor = make_executor(args.workers, args.scheduler, ex, gb, ex_where, gb_where)
            inv = store.begin_invocation(study.name, preset.name, command)
            camp = Campaign(study, store, executor, preset=preset.name, out_dir=out,
                            stream=stream, progress_interval=args.progress_every,
                            invocation=inv)
            try:
                result = camp.run()
                status = "done"
            except CampaignIncomplete:
                status = "incomplete"
                raise
            except KeyboardInterrupt:
                status = "interrupted"
                raise
            finally:
                with deferred_signals():  # a second Ctrl-C must not cut the clean-up short
                    executor.shutdown(cancel=status != "done")
                    try:
                        store.end_invocation(
                            inv, status, camp.n_computed, camp.n_reused, camp.n_failed,
                            None if result is None
                            else summary(json.loads(result_json(result))))
                    except StoreError:  # the disk is full: the reason already on its way
                        pass
    except KeyboardInterrupt as exc:
        with deferred_signals():
            if executor is not None and status != "interrupted":
                executor.shutdown(cancel=True)  # stopped while the executor started
            done = store.counts().get("done", 0)
            store.close()
        name = exc.name if isinstance(exc, Interrupted) else "SIGINT"
        signum = exc.signum if isinstance(exc, Interrupted) else 2
        computed = camp.n_computed if camp else 0
        stopped = camp.n_interrupted if camp else 0
        print(f"demcal calibrate: stopped by {name}. {done} finished run(s) are kept in "
              f"{store_path} ({computed} computed by this invocation); {stopped} unfinished "
              "run(s) (running or queued) were stopped and marked interrupted. To resume, "
              f"run the same command again (finished runs are reused):\n  {command}",
              file=sys.stderr)
        # the stop signals stay ignored until this process exits: a second one that
        # lands now, after the message, must not turn the clean stop into a kill (the
        # end-to-end test saw it at 50 ms); lifecycle.restore_signals is for callers
        # that go on
        return 128 + signum
    except BaseException:
        store.close()
        raise
    try:
        from demcal.campaign.files import atomic_write
        from demcal.campaign.routes import compare_routes

        result = json.loads(result_json(result))  # plain JSON: report and exports read that
        result["routes"] = compare_routes(store, study.name, preset.name, summary(result))
        atomic_write(out / "result.json", json.dumps(result, indent=1))
        report = write_report(result, out)
        exports = write_exports(result, out)
        if args.method == "bayes":
            from demcal.campaign.bayes import posterior_csv

            exports["posterior_csv"] = posterior_csv(result, out / "posterior.csv")
    except OSError as exc:
        raise InputError("--out", f"cannot write the report in {out}: {reason(exc)}. Every "
                         f"simulation is kept in {store_path}: free some space and run the "
                         "same command again (nothing is recomputed)") from None
    finally:
        store.close()
    r = result["runs"]
    failed = (f", {r['failed']} failed (kept in the store with their reason; the next "
              "invocation computes them again)" if r.get("failed") else "")
    print(f"demcal calibrate: {r['total']} simulations ({r['computed']} computed, "
          f"{r['reused']} reused from {store_path}{failed}) in {result['wall_s']:.1f} s",
          file=sys.stderr)
    print(f"report:  {report['html']}\n         {report['markdown']}", file=sys.stderr)
    for k, v in exports.items():
        print(f"{k + ':':<20} {v}", file=sys.stderr)
    if args.json:
        print(json.dumps(summary(result), indent=1))
    else:
        print(f"report: {report['html']}")
        print(f"exports: {out}")
    return 0
