"""Run by ``test_batch_cuda.py`` in a process of its own with ``NUMBA_ENABLE_CUDASIM=1``:
the CUDA kernel of the batched backend under numba-cuda's simulator (one OS thread per
CUDA thread, two blocks of eight, grid barriers and atomics as on a GPU), two replicas
against the CPU engine; prints one JSON line."""

import json
import sys

import numpy as np

from demcal.dem import Simulation
from demcal.dem.batch import Gateway, run_batched

sys.path.insert(0, __file__.rsplit("/", 1)[0])
import test_batch as T  # noqa: E402

#: a ball resting on the plate, a second one hitting it obliquely with spin: sphere-wall
#: and sphere-sphere contacts opening and closing within ~150 steps
BODIES = [("ball", (0.0, 0.0, 1.2e-3), (1, 0, 0, 0), (0, 0, 0), (0, 0, 0)),
          ("ball", (0.0023, 0.0004, 0.0019), (1, 0, 0, 0), (-0.6, -0.1, -0.3), (0, 80, 0))]


def main(n_steps):
    models = [T._model(e=0.5, mu=0.5, bodies=BODIES),
              T._model(e=0.2, mu=0.3, mu_r=0.1, e_w=0.7, bodies=BODIES)]
    t_end = (n_steps - 0.25) * T.DT
    ref = [Simulation(m, dt=T.DT, threads=1) for m in models]
    for s in ref:
        s.record_diagnostics(10)
        s.run(t_end)
    bat = [Simulation(m, dt=T.DT, threads=1) for m in models]
    for s in bat:
        s.record_diagnostics(10)
    gw = Gateway("cuda")
    out = run_batched([lambda s=s: s.run(t_end) for s in bat], gateway=gw)
    errors = [repr(o) for o in out if isinstance(o, BaseException)]
    rel = {}
    for what in ("body_pos", "body_vel", "body_angmom"):
        rel[what] = max(T._pair(b, r, what) for b, r in zip(bat, ref, strict=True))
    contacts = [max(h["coordination"] for h in s.history) for s in ref]
    walls = [max(h["wall_contacts"] for h in s.history) for s in ref]
    same = all([(h["coordination"], h["wall_contacts"]) for h in b.history]
               == [(h["coordination"], h["wall_contacts"]) for h in r.history]
               for b, r in zip(bat, ref, strict=True))
    print(json.dumps({"errors": errors, "rel": rel, "steps": [s.step_count for s in bat],
                      "ref_steps": [s.step_count for s in ref], "pair_contacts": contacts,
                      "wall_contacts": walls, "same_counts": same,
                      "replicas_differ": float(np.abs(bat[0].state.body_vel
                                                      - bat[1].state.body_vel).max())}))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 150)
