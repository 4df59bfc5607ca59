"""Virtual tests a campaign can run, and the picklable task a worker executes.

A *virtual test* is a function ``fn(**kwargs) -> result`` where ``result`` is a dict
or has ``to_dict()``; the campaign passes ``plate``, ``n_grains``, ``seed``, ``pairs``
(``{"PAIR.PROPERTY": value}`` for every calibrated coefficient), ``shear_modulus``,
the study's ``options``, and -- when the function accepts them -- ``progress`` (a
callback), ``out_dir`` (a folder for pictures) and ``system`` (the study's
:class:`demcal.system.System`: particle, grain, materials as simulated, pair table; the
particle's shear modulus is then the system's and ``shear_modulus`` is not passed).
``"repose"`` (the funnel pile,
:func:`demcal.virtual.repose.run_repose`), ``"level"`` (the leveling blade,
:func:`demcal.virtual.level.run_level`) and ``"shear"`` (the direct shear box,
:func:`demcal.virtual.shear.run_shear`) ship; tests register cheap stand-ins with
:func:`register`. Functions must be importable module-level functions so that they
pickle by reference into worker processes.
"""

from __future__ import annotations

import inspect
import json
import math
import os
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: arguments the campaign itself gives every run; a study's options cannot set them
RESERVED = ("plate", "n_grains", "seed", "pairs", "shear_modulus", "progress", "out_dir",
            "apparatus", "system")


@dataclass(frozen=True)
class VirtualTest:
    """A registered virtual test: its function, the version that enters run hashes, and
    optionally ``check(options, where)``, which raises InputError for a bad option
    before any run (by default the options are checked against ``fn``'s parameters)."""

    name: str
    fn: Callable[..., Any]
    version: Callable[[], str] | str
    check: Callable[[dict, str], None] | None = None

    def engine_version(self) -> str:
        return self.version() if callable(self.version) else str(self.version)

    def check_options(self, options: dict, where: str = "virtual_test.options") -> None:
        """Raise InputError naming ``where.KEY`` for an option this test cannot take."""
        from demcal.errors import InputError

        for k in options:
            if k in RESERVED:
                raise InputError(f"{where}.{k}", f"set by the campaign for every run "
                                 f"({', '.join(RESERVED)} are not options)")
        if self.check is not None:
            self.check(options, where)
        else:
            check_against_signature(self.fn, options, where)


def check_against_signature(fn, options: dict, where: str, exclude=()) -> None:
    """Every option must be a parameter of ``fn`` but ``exclude`` (anything goes if it
    takes ``**kw``)."""
    from demcal.errors import InputError

    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    names = [n for n, p in params.items() if p.kind in (
        inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
        and n not in RESERVED and n not in exclude]
    for k in options:
        if k not in names:
            raise InputError(f"{where}.{k}", f"not an option of this virtual test; "
                             f"accepted: {', '.join(names)}")


def _repose(**kw):
    from demcal.virtual.repose import run_repose

    if "apparatus" in kw:  # the study file's table: run_repose reads it as its geometry
        kw["geometry"] = kw.pop("apparatus")
    return run_repose(**kw)


def _check_repose(options: dict, where: str) -> None:
    """The funnel test's options, checked as run_repose will take them
    (:func:`demcal.virtual.repose.check_options`: names, choices and ranges)."""
    from demcal.virtual.repose import check_options

    check_options(options, where)


def _level(**kw):
    """The leveling test (:func:`demcal.virtual.level.run_level`): the study's
    ``[level]`` apparatus comes as ``apparatus`` (a table, lengths in mm), the plate is
    the blade's material."""
    from demcal.virtual.level import run_level

    return run_level(**kw)


def _check_level(options: dict, where: str) -> None:
    """The leveling test's options: parameters of run_level (the campaign's own
    arguments excluded, :data:`RESERVED`)."""
    from demcal.virtual.level import run_level

    check_against_signature(run_level, options, where)


def _shear(**kw):
    """The direct shear test (:func:`demcal.virtual.shear.run_shear`): the study's
    ``[shear]``-style apparatus comes as ``apparatus`` (a table, lengths in mm), the
    plate is the lid's and the walls' material; the response is its peak angle."""
    from demcal.virtual.shear import run_shear

    return run_shear(**kw)


def _check_shear(options: dict, where: str) -> None:
    """The shear test's options: parameters of run_shear (the campaign's own arguments
    excluded, :data:`RESERVED`), the normal stresses checked."""
    from demcal.virtual.shear import check_normal_stresses, run_shear

    check_against_signature(run_shear, options, where)
    if "normal_stresses" in options:
        check_normal_stresses(options["normal_stresses"], f"{where}.normal_stresses")


#: packages whose code decides a pile's angle: their source enters the engine version
ENGINE_PACKAGES = ("dem", "virtual", "grain", "imaging")


def source_digest(packages=ENGINE_PACKAGES) -> str:
    """SHA-256 (12 hex) of the Python sources of ``demcal.<package>`` for each package.

    A released version number does not change while the engine is being developed; the
    digest does, so a store never reuses a run computed by different engine code.
    """
    import hashlib

    import demcal

    root = Path(demcal.__file__).parent
    h = hashlib.sha256()
    for pkg in packages:
        for f in sorted((root / pkg).rglob("*.py")):
            h.update(str(f.relative_to(root)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:12]


def _demcal_version() -> str:
    import demcal

    return f"demcal {demcal.__version__}; engine source {source_digest()}"


REGISTRY: dict[str, VirtualTest] = {
    "repose": VirtualTest("repose", _repose, _demcal_version, _check_repose),
    "level": VirtualTest("level", _level, _demcal_version, _check_level),
    "shear": VirtualTest("shear", _shear, _demcal_version, _check_shear),
}


def register(name: str, fn: Callable[..., Any], version: str = "0",
             check: Callable[[dict, str], None] | None = None) -> None:
    """Register (or replace) a virtual test under ``name`` (``check``: see VirtualTest)."""
    REGISTRY[name] = VirtualTest(name, fn, version, check)


def get_test(name: str) -> VirtualTest:
    from demcal.errors import InputError

    if name not in REGISTRY:
        raise InputError(
            "virtual_test.name", f"unknown virtual test {name!r}; known: {', '.join(REGISTRY)}"
        )
    return REGISTRY[name]


class ProgressFile:
    """A progress callback that a worker calls; writes ``{"t": simulated s, ...}`` to a file.

    Written atomically (temporary file + rename) at most every ``every`` wall seconds, so
    the main process can poll a folder of these without locks. Accepts what a test
    hands it: a number (simulated seconds), a dict (``t``/``time``/``simulated_s``,
    ``t_end``) or an object with such attributes.
    """

    def __init__(self, path: str | os.PathLike, every: float = 1.0, t_end: float | None = None):
        self.path = str(path)
        self.every = every
        self.t_end = t_end
        self._last = 0.0

    def __call__(self, *args, **kwargs):
        now = time.monotonic()
        if now - self._last < self.every:
            return
        self._last = now
        info = _progress_info(args, kwargs)
        if self.t_end is not None:
            info.setdefault("t_end", float(self.t_end))
        tmp = self.path + ".tmp"
        try:
            with open(tmp, "w") as fh:
                json.dump(info, fh)
            os.replace(tmp, self.path)
        except OSError:  # progress is best effort; the run must not die of it
            pass


def _progress_info(args, kwargs) -> dict:
    src: Any = kwargs or (args[0] if args else {})
    if len(args) >= 2 and all(isinstance(a, int | float) for a in args[:2]):
        return {"t": float(args[0]), "t_end": float(args[1])}
    if isinstance(src, int | float):
        return {"t": float(src)}
    get = src.get if isinstance(src, dict) else (lambda k, _s=src: getattr(_s, k, None))
    out = {}
    for key in ("t", "time", "simulated_s", "sim_time"):
        v = get(key)
        if isinstance(v, int | float):
            out["t"] = float(v)
            break
    for key in ("t_end", "end", "total"):
        v = get(key)
        if isinstance(v, int | float):
            out["t_end"] = float(v)
            break
    for key in ("inserted", "n_bodies", "stage", "phase", "kinetic"):
        v = get(key)
        if isinstance(v, int | float | str):
            out[key] = v
    return out


def accepts(fn, name: str) -> bool:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return False
    return name in sig.parameters or any(
        p.kind is inspect.Parameter.VAR_KEYWORD for p in sig.parameters.values()
    )


def _plain(x):
    """JSON-safe copy of a result (numpy scalars/arrays to Python, paths to str)."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, Path):
        return str(x)
    if hasattr(x, "tolist"):
        return x.tolist()
    if isinstance(x, float | int | str | bool) or x is None:
        return x
    return str(x)


#: fields of a result that a sound simulation always has finite (NaN angles are allowed:
#: a pile too flat to measure says so in its note)
MUST_BE_FINITE = ("kinetic_energy_j", "simulated_s", "n_grains", "dt_s")


def unstable(d: dict) -> str | None:
    """Why a test's result shows a simulation gone wrong, or None.

    The engine stops a run whose overlaps exceed its limit or whose bodies leave the
    domain or turn NaN (``SimulationError``, the run fails with its text); this is the
    wrapper's second look: an infinite number anywhere in the result, or a non-finite
    kinetic energy, time, grain count or time step (:data:`MUST_BE_FINITE`).
    """
    for k in MUST_BE_FINITE:
        v = d.get(k)
        if isinstance(v, float) and not math.isfinite(v):
            return f"{k} is {v!r}"
    for k, v in d.items():
        if isinstance(v, float) and math.isinf(v):
            return f"{k} is {v!r}"
    return None


def execute_run(fn: Callable[..., Any], kwargs: dict, progress_path: str | None = None,
                out_dir: str | None = None) -> dict:
    """Run one simulation in a worker; never raises (failures come back as text).

    Returns ``{"status": "done"|"failed", "responses": dict|None, "error": str|None,
    "wall_s": float, "host": str, "pid": int}``. The worker computes only; the main
    process writes the store. A result that :func:`unstable` rejects is failed, its
    responses kept for the record.
    """
    t0 = time.perf_counter()
    kw = dict(kwargs)
    if progress_path and accepts(fn, "progress"):
        kw["progress"] = ProgressFile(progress_path, t_end=kw.get("t_end"))
    if out_dir and accepts(fn, "out_dir"):
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        kw["out_dir"] = out_dir
    try:
        res = fn(**kw)
        d = _plain(res.to_dict() if hasattr(res, "to_dict") else dict(res))
        bad = unstable(d)
        out = ({"status": "done", "responses": d, "error": None} if bad is None else
               {"status": "failed", "responses": d, "error": f"unstable simulation: {bad}"})
    except Exception as exc:  # kept with its text in the store, retried next invocation
        out = {
            "status": "failed",
            "responses": None,
            "error": f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=8)}",
        }
    finally:
        if progress_path:
            try:
                os.remove(progress_path)
            except OSError:
                pass
    out.update(wall_s=time.perf_counter() - t0, host=os.uname().nodename, pid=os.getpid())
    return out
