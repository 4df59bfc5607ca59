"""The CPU driver of the batched step (private): the phases of ``_phases.py`` in order.

The reference of the GPU driver (``_cuda.py``), which runs the same phases from every
thread of one cooperative launch with a grid barrier between them. Serial: it exists
to check the batched logic against the CPU engine, not to be fast (the CPU engine's
``run_chunk_kernel`` is the fast CPU path).
"""

from numba import njit

from demcal.dem.batch._phases import (
    any_active,
    any_building,
    bin_phase,
    built_phase,
    built_replica_phase,
    clock_phase,
    control_phase,
    count_phase,
    fill_phase,
    force_phase,
    integrate_phase,
    overlap_phase,
    prefix_buckets_phase,
    rows_phase,
    scatter_phase,
    tile_phase,
    zero_buckets_phase,
)


@njit(cache=True)
def run_batch_cpu(n_steps, normal, rolling, params, rep, cells, tables, bodies, spheres, walls,
                  lists, work):
    """Advance every active replica until it stops (``rep.status``), at most ``n_steps``
    steps; returns the steps the longest-running replica did."""
    for step in range(n_steps):
        control_phase(0, 1, rep, params, bodies)
        if not any_active(rep):
            return step
        if any_building(rep):
            zero_buckets_phase(0, 1, rep, cells)
            bin_phase(0, 1, rep, cells, spheres, lists)
            prefix_buckets_phase(0, 1, rep, cells)
            scatter_phase(0, 1, rep, cells, lists)
            count_phase(0, 1, rep, cells, spheres, walls, lists)
            rows_phase(0, 1, rep, lists)
            fill_phase(0, 1, rep, cells, spheres, walls, lists)
            built_phase(0, 1, rep, spheres, lists)
            built_replica_phase(0, 1, rep)
        force_phase(0, 1, rep, normal, rolling, spheres, bodies, walls, tables, lists, work)
        tile_phase(0, 1, rep, work)
        overlap_phase(0, 1, rep, params, work)
        integrate_phase(0, 1, rep, bodies, spheres, lists, work, params)
        clock_phase(0, 1, rep, bodies, walls, work)
    return n_steps
