"""The CUDA driver of the batched step (private, numba-cuda): one cooperative launch per
chunk, the phases of ``_phases.py`` separated by grid barriers.

The phases, the CPU engine's contact helpers and its laws are compiled for the GPU
from their own source: :func:`~demcal.dem.batch._phases.rebind` gives each function the
same code with a few global names bound to the CUDA side's choices, the laws of the
model (``normal_law`` / ``rolling_law``: the CPU engine picks them through a Numba
``overload``, which numba-cuda 0.30 does not lower, so here they are bound by name, as a
template is instantiated) and ``cuda.atomic.add`` for the cell sort's counters. Every
other callee (``advance_body``, ``wall_distance``, ``_find_history``, the closest
points, the rotation algebra) is a CPU ``@njit`` function that numba-cuda compiles as a
device function as it stands.

:func:`ptx` compiles the kernel to PTX for a named compute capability without a GPU
(NVVM only), which the tests use to keep the GPU build honest on machines without one.
"""

from __future__ import annotations

import contextlib
import math
import types

import numba
import numpy as np

from demcal.dem import _forces, _laws
from demcal.dem.batch import _phases as PH
from demcal.dem.batch._phases import rebind

#: threads per block of the launch
THREADS = 128
#: blocks, threads per block under numba-cuda's simulator (tests)
SIMULATOR_GRID = (2, 8)

_PHASES = ("control_phase", "zero_buckets_phase", "bin_phase", "prefix_buckets_phase",
           "scatter_phase", "count_phase", "rows_phase", "fill_phase", "built_phase",
           "built_replica_phase", "force_phase", "tile_phase", "overlap_phase", "integrate_phase",
           "clock_phase")


def _cuda():
    from numba import cuda

    return cuda


def _atomic_add(a, i, v):
    return cuda.atomic.add(a, i, v)  # noqa: F821 - bound by build_kernel


def _batch_kernel(n_steps, normal, rolling, params, rep, cells, tables, bodies, spheres, walls,
                  lists, work, out):
    t = cuda.grid(1)  # noqa: F821 - the names below are bound by build_kernel
    stride = cuda.gridsize(1)  # noqa: F821
    grid = cuda.cg.this_grid()  # noqa: F821
    steps = n_steps
    for step in range(n_steps):
        control_phase(t, stride, rep, params, bodies)  # noqa: F821
        grid.sync()
        if not any_active(rep):  # noqa: F821
            steps = step
            break
        if any_building(rep):  # noqa: F821
            zero_buckets_phase(t, stride, rep, cells)  # noqa: F821
            grid.sync()
            bin_phase(t, stride, rep, cells, spheres, lists)  # noqa: F821
            grid.sync()
            prefix_buckets_phase(t, stride, rep, cells)  # noqa: F821
            grid.sync()
            scatter_phase(t, stride, rep, cells, lists)  # noqa: F821
            grid.sync()
            count_phase(t, stride, rep, cells, spheres, walls, lists)  # noqa: F821
            grid.sync()
            rows_phase(t, stride, rep, lists)  # noqa: F821
            grid.sync()
            fill_phase(t, stride, rep, cells, spheres, walls, lists)  # noqa: F821
            grid.sync()
            built_phase(t, stride, rep, spheres, lists)  # noqa: F821
            built_replica_phase(t, stride, rep)  # noqa: F821
            grid.sync()
        force_phase(t, stride, rep, normal, rolling, spheres, bodies, walls, tables,  # noqa: F821
                    lists, work)
        grid.sync()
        tile_phase(t, stride, rep, work)  # noqa: F821
        grid.sync()
        overlap_phase(t, stride, rep, params, work)  # noqa: F821
        grid.sync()
        integrate_phase(t, stride, rep, bodies, spheres, lists, work, params)  # noqa: F821
        grid.sync()
        clock_phase(t, stride, rep, bodies, walls, work)  # noqa: F821
        grid.sync()
    if t == 0:
        out[0] = steps


def _law(table, cls):
    for pcls, law in table.values():
        if pcls is cls:
            return law
    raise KeyError(cls)


def _simulated():
    from numba import config

    return bool(config.ENABLE_CUDASIM)


def _as_python(fn, names, memo):
    """``fn`` with every compiled callee, recursively, replaced by its Python function
    (and ``names`` bound): numba-cuda's simulator runs kernels as Python, and a CPU
    ``@njit`` callee cannot take its simulated device arrays."""
    from numba.core.dispatcher import Dispatcher

    f = getattr(fn, "py_func", fn)
    if f in memo:
        return memo[f]
    g = dict(f.__globals__)
    out = types.FunctionType(f.__code__, g, f.__name__, f.__defaults__, f.__closure__)
    memo[f] = out
    co_names = set(f.__code__.co_names)
    for name in co_names:
        v = g.get(name)
        if name in names:
            g[name] = names[name]
        elif isinstance(v, Dispatcher):
            g[name] = _as_python(v, names, memo)
        elif isinstance(v, types.ModuleType) and v.__name__.startswith("demcal."):
            # module.function calls (``geo.closest_point_of_kind``)
            g[name] = types.SimpleNamespace(**{
                a: _as_python(x, names, memo) if isinstance(x, Dispatcher) else x
                for a, x in vars(v).items() if a in co_names})
    return out


def build_kernel(normal_cls, rolling_cls):
    """The kernel (a Python function ready for ``cuda.jit``) for one pair of law classes,
    every callee bound: the same source as the CPU driver's phases."""
    cuda = _cuda()
    normal = _law(_laws.NORMAL_LAWS, normal_cls)
    rolling = _law(_laws.ROLLING_LAWS, rolling_cls)
    if _simulated():
        memo = {}
        # a simulated device function: the simulator gives it the thread's cuda module
        aa = cuda.jit(device=True)(rebind(_atomic_add, cuda=cuda))
        names = {"normal_law": normal, "rolling_law": rolling, "atomic_add": aa,
                 "pair_contact_b": rebind(_forces.pair_contact, partner_share=PH._no_share),
                 "wall_contact_b": rebind(_forces.wall_contact,
                                          wall_share=PH._sphere_wall_share)}
        names = {k: v if k == "atomic_add" else
                 _as_python(v, {"normal_law": normal, "rolling_law": rolling}, memo)
                 for k, v in names.items()}
        for name in (*_PHASES, "any_active", "any_building"):
            names[name] = _as_python(getattr(PH, name), names, memo)
        return _as_python(rebind(_batch_kernel, cuda=cuda), names, memo)

    def dev(fn, **names):
        return cuda.jit(device=True)(rebind(fn, **names))

    pc = dev(_forces.pair_contact, normal_law=normal, rolling_law=rolling,
             partner_share=PH._no_share)
    wc = dev(_forces.wall_contact, normal_law=normal, rolling_law=rolling,
             wall_share=PH._sphere_wall_share)
    aa = cuda.jit(device=True)(rebind(_atomic_add, cuda=cuda))
    bound = {name: dev(getattr(PH, name), pair_contact_b=pc, wall_contact_b=wc, atomic_add=aa)
             for name in _PHASES}
    return rebind(_batch_kernel, cuda=cuda, any_active=PH.any_active,
                  any_building=PH.any_building, **bound)


def _args(batch, out):
    return (0, batch.normal, batch.rolling, batch.params, batch.rep, batch.cells, batch.tables,
            batch.bodies, batch.spheres, batch.walls, batch.lists, batch.work, out)


def signature(batch):
    """The kernel's argument types for ``batch`` (host arrays type as device arrays)."""
    out = np.zeros(1, np.int64)
    return tuple(numba.typeof(a) for a in _args(batch, out))


@contextlib.contextmanager
def _without_device(cc):
    """numba-cuda asks the current device for its compute capability when it compiles a
    device function; without a GPU, answer ``cc`` (PTX generation needs NVVM only)."""
    import numba.cuda.dispatcher as cdisp

    real = cdisp.get_current_device
    cdisp.get_current_device = lambda: types.SimpleNamespace(compute_capability=cc)
    try:
        yield
    finally:
        cdisp.get_current_device = real


def ptx(batch, cc=(9, 0)):
    """PTX of the kernel for ``batch``'s laws and array types, for compute capability
    ``cc``, compiled without a GPU: (ptx text, the kernel's Python function)."""
    cuda = _cuda()
    fn = build_kernel(type(batch.normal), type(batch.rolling))
    with _without_device(cc):
        text, _ = cuda.compile_ptx(fn, signature(batch), cc=cc)
    return text, fn


def _to_device(cuda, nt, pairs):
    """A copy of NamedTuple ``nt`` with every array field on the device (nested tuples
    too); ``pairs`` collects (host, device) for the copy back."""
    vals = []
    for v in nt:
        if isinstance(v, np.ndarray):
            d = cuda.to_device(v)
            pairs.append((v, d))
            vals.append(d)
        elif isinstance(v, tuple) and hasattr(v, "_fields"):
            vals.append(_to_device(cuda, v, pairs))
        else:
            vals.append(v)
    return type(nt)(*vals)


class CudaDriver:
    """Compiles the kernel once per pair of law classes and runs batches on the GPU."""

    def __init__(self):
        cuda = _cuda()
        if not cuda.is_available():
            raise RuntimeError("the cuda backend needs an NVIDIA GPU and its driver "
                               "(numba.cuda.is_available() is False); use backend='cpu'")
        self._kernels = {}

    def kernel(self, batch):
        key = (type(batch.normal), type(batch.rolling))
        if key not in self._kernels:
            self._kernels[key] = _cuda().jit(build_kernel(*key))
        return self._kernels[key]

    def run(self, n_steps, batch):
        """Advance ``batch`` (host arrays, updated in place) by at most ``n_steps``."""
        cuda = _cuda()
        k = self.kernel(batch)
        pairs = []
        dev = [_to_device(cuda, x, pairs) if isinstance(x, tuple) and hasattr(x, "_fields")
               and x is not batch.normal and x is not batch.rolling else x
               for x in (batch.params, batch.rep, batch.cells, batch.tables, batch.bodies,
                         batch.spheres, batch.walls, batch.lists, batch.work)]
        out = cuda.to_device(np.zeros(1, np.int64))
        ns = batch.spheres.sphere_pos.shape[0]
        nb = batch.bodies.body_pos.shape[0]
        width = max(ns, nb, batch.cells.count.shape[0], len(batch.sims), 1)
        spec = k.specialize(int(n_steps), batch.normal, batch.rolling, *dev, out)
        blocks = math.ceil(width / THREADS)
        threads = THREADS
        if _simulated():
            # numba-cuda's simulator (one OS thread per CUDA thread): a small grid
            blocks, threads = min(blocks, SIMULATOR_GRID[0]), SIMULATOR_GRID[1]
        else:
            # a cooperative grid must be co-resident: at most this many blocks (a method
            # of the compiled kernel, not of the specialised dispatcher)
            compiled = next(iter(spec.overloads.values()))
            blocks = min(blocks, compiled.max_cooperative_grid_blocks(THREADS))
        spec[blocks, threads](int(n_steps), batch.normal, batch.rolling, *dev, out)
        cuda.synchronize()
        for host, d in pairs:
            d.copy_to_host(host)
        return int(out.copy_to_host()[0])
