"""``[run]``: how long one simulation may take, and where the simulations run.

    [run]
    timeout_s = 900     # wall seconds; a run still going then is failed with its reason
    executor = "gpu"    # local (default) | serial | dask | gpu; --executor overrides it
    gpu_backend = "cuda"  # with executor gpu: cuda (default) | cpu; --gpu-backend overrides

A run past its timeout is failed ("timed out after N s"), its worker is stopped (a local
worker process is killed and replaced; a Dask task is cancelled) and the campaign goes
on: the run counts as missing, as a failed run does, and the next invocation computes it
again. ``executor`` and ``gpu_backend`` choose the executor as ``--executor`` and
``--gpu-backend`` do (the command line wins; :mod:`demcal.campaign.executors`); they
enter no run's inputs, so a run computed by one executor is reused by any other.
Without ``timeout_s`` the timeout follows the plan's per-run estimate (the mean
wall time of the runs already finished, in the store or by this invocation, as
``demcal calibrate --plan`` estimates it): :data:`DEFAULT_FACTOR` times it, at least
:data:`DEFAULT_FLOOR_S`; before any run has finished there is no timeout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from demcal.errors import InputError, check_range, range_text

#: the accepted range of ``run.timeout_s`` [s]: a second up to 30 days
TIMEOUT_RANGE = (1.0, 30 * 86400.0)
#: the default timeout is this many times the per-run estimate: a run's wall time varies
#: by about 2x with its parameters on one machine (docs/virtual_lab.md), and a loaded
#: machine may double it again; 10x leaves room for both and still ends a hung worker
DEFAULT_FACTOR = 10.0
#: ... and never shorter than this [s] (a stand-in or a tiny test finishes in milliseconds)
DEFAULT_FLOOR_S = 60.0


#: the fields of ``[run]``
FIELDS = ("timeout_s", "executor", "gpu_backend")


@dataclass(frozen=True)
class RunSettings:
    """``[run]``: ``timeout_s`` [s] (None: from the per-run estimate); ``executor`` and
    ``gpu_backend`` (None: the command line's, else the defaults: local, cuda)."""

    timeout_s: float | None = None
    executor: str | None = None
    gpu_backend: str | None = None

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in FIELDS if getattr(self, k) is not None}

    @classmethod
    def from_dict(cls, d, where: str = "run") -> RunSettings:
        from demcal.campaign.executors import EXECUTORS, GPU_BACKENDS

        if not isinstance(d, dict):
            raise InputError(where, f"expected a table, got {type(d).__name__}")
        extra = sorted(set(d) - set(FIELDS))
        if extra:
            raise InputError(f"{where}.{extra[0]}",
                             f"unknown field; accepted here: {', '.join(FIELDS)}")
        kw = {}
        for name, accepted in (("executor", EXECUTORS), ("gpu_backend", GPU_BACKENDS)):
            if name in d:
                if d[name] not in accepted:
                    raise InputError(f"{where}.{name}", f"expected one of "
                                     f"{', '.join(accepted)}, got {d[name]!r:.60}")
                kw[name] = d[name]
        if kw.get("gpu_backend") is not None and kw.get("executor") not in (None, "gpu"):
            raise InputError(f"{where}.gpu_backend", f"applies to executor \"gpu\" only, "
                             f"not to {kw['executor']!r}")
        if "timeout_s" in d:
            lo, hi = TIMEOUT_RANGE
            v = d["timeout_s"]
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise InputError(f"{where}.timeout_s", "expected a number of seconds in the "
                                 f"accepted range {range_text(lo, hi)}, got {v!r:.60}")
            kw["timeout_s"] = check_range(f"{where}.timeout_s", v, lo=lo, hi=hi, finite=True)
        return cls(**kw)

    def timeout(self, wall_times) -> float | None:
        """The timeout [s] for the next run, given the wall times of finished runs."""
        if self.timeout_s is not None:
            return float(self.timeout_s)
        w = [float(x) for x in wall_times if x is not None and math.isfinite(x)]
        if not w:
            return None
        return max(DEFAULT_FLOOR_S, DEFAULT_FACTOR * sum(w) / len(w))


def executor_choice(run: RunSettings | None, executor: str | None = None,
                    gpu_backend: str | None = None) -> tuple:
    """``(executor, gpu_backend, where, backend_where)``: the command line's choice where
    given, else the study file's ``[run]``, with the name of where each came from (for
    the error that names it)."""
    run = run or RunSettings()
    ex, ex_where = (executor, "--executor") if executor is not None else (
        run.executor, "run.executor")
    if gpu_backend is not None:
        gb, gb_where = gpu_backend, "--gpu-backend"
    else:  # the study's, where it applies; the default named beside the executor's source
        gb = run.gpu_backend if ex in (None, "gpu") else None
        gb_where = "run.gpu_backend" if gb is not None or executor is None else "--gpu-backend"
    return ex, gb, ex_where, gb_where


__all__ = ["RunSettings", "TIMEOUT_RANGE", "DEFAULT_FACTOR", "DEFAULT_FLOOR_S", "FIELDS",
           "executor_choice"]
