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

Nothing here is imported by ``import demcal``; numba-cuda only by the ``cuda`` backend.
"""

from demcal.dem.batch.gateway import BACKENDS, BatchCancelled, Gateway, run_batched

__all__ = ["BACKENDS", "BatchCancelled", "Gateway", "run_batched"]
