"""demcal.dem.batch: many replicas of a virtual test advanced together (the GPU backend).

- :func:`run_batched` / :class:`Gateway` (``gateway``): run many tasks (virtual tests,
  unchanged) in threads; their simulations' chunks are packed into one batch per round.
- ``pack``: many Simulations in one flat set of arrays (replica ranges, a block-diagonal
  pair table) and back.
- ``_phases``: one batched time step as phases over spheres, bodies and replicas,
  written once; ``_cpu`` runs them serially (the reference), ``_cuda`` in one
  cooperative CUDA launch (numba-cuda). The contact laws, contact helpers, history carry
  and integrator are the CPU engine's own functions (``docs/engine.md``, "The GPU
  backend").

Nothing here is imported by ``import demcal``; the names below load on first use, so
that ``Simulation._run_chunk``'s look at ``batch.context`` costs every CPU simulation
nothing more; numba-cuda only by the ``cuda`` backend.
"""

__all__ = ["BACKENDS", "BatchCancelled", "Gateway", "run_batched"]


def __getattr__(name):
    if name in __all__:
        from demcal.dem.batch import gateway

        return getattr(gateway, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
