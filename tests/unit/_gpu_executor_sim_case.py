"""Run by ``test_campaign_gpu_executor.py`` in a process of its own with
``NUMBA_ENABLE_CUDASIM=1``: the gpu executor with its default backend, ``cuda`` (the
CUDA kernel under numba-cuda's simulator, as ``tests/physics/test_batch_cuda.py`` runs
it), under a campaign runner: a stage of two runs of a two-ball impact on the plate,
against the serial executor on the CPU engine; prints one JSON line."""

import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parents[1] / "physics"))
import _batch_sim_case as C  # noqa: E402
import test_batch as T  # noqa: E402

from demcal.campaign.executors import SerialExecutor, describe, make_executor  # noqa: E402
from demcal.campaign.runner import Runner  # noqa: E402
from demcal.campaign.schema import load_study  # noqa: E402
from demcal.campaign.store import Store  # noqa: E402
from demcal.campaign.tasks import VirtualTest  # noqa: E402
from demcal.dem import Simulation  # noqa: E402

N_STEPS = 120


def impact(plate="steel", n_grains=0, seed=0, pairs=None, **_):
    """A virtual test: the two balls of ``_batch_sim_case`` for N_STEPS steps, the
    ball-ball restitution and friction from the campaign's pairs."""
    e = pairs["wheat-wheat.restitution"]
    sim = Simulation(T._model(e=e, mu=pairs["wheat-wheat.static_friction"], bodies=C.BODIES),
                     dt=T.DT, threads=1)
    sim.run((N_STEPS - 0.25) * T.DT)
    v = np.asarray(sim.state.body_vel)
    return {"speed": float(np.linalg.norm(v[1])), "vel": v.tolist(),
            "steps": int(sim.step_count), "simulated_s": float(sim.t)}


def main():
    s = load_study()
    s = replace(s, virtual_test=replace(s.virtual_test, name="impact"),
                target=replace(s.target, response="speed"))
    test = VirtualTest("impact", impact, "impact 1")
    tmp = Path(tempfile.mkdtemp())
    out = {}
    for name in ("gpu", "serial"):
        ex = make_executor(2, executor="gpu") if name == "gpu" else SerialExecutor()
        store = Store(tmp / f"{name}.sqlite")
        run = Runner(s, test, store, ex, tmp / name)
        specs = [run.spec("screening", f"p{i}", 0, 7 + i, "steel",
                          {"wheat-wheat.restitution": e, "wheat-wheat.static_friction": mu})
                 for i, (e, mu) in enumerate(((0.5, 0.5), (0.2, 0.3)))]
        resp = run.run_batch("screening", specs)
        ex.shutdown()
        out[name] = {"hashes": [x.hash for x in specs], "resp": resp, "ex": describe(ex),
                     "counts": run.counts().to_dict(), "store": store,
                     "gateway": ex.counts() if name == "gpu" else None}
    # the gpu store run again on the CPU engine: every run reused
    again = Runner(s, test, out["gpu"]["store"], SerialExecutor(), tmp / "again")
    again.run_batch("screening", [again.spec("screening", f"p{i}", 0, 7 + i, "steel", {
        "wheat-wheat.restitution": e, "wheat-wheat.static_friction": mu})
        for i, (e, mu) in enumerate(((0.5, 0.5), (0.2, 0.3)))])
    g, c = out["gpu"], out["serial"]
    rel = max(float(np.abs(np.subtract(a["vel"], b["vel"])).max() / np.abs(b["vel"]).max())
              for a, b in zip(g["resp"], c["resp"], strict=True))
    print(json.dumps({"hashes_equal": g["hashes"] == c["hashes"], "executor": g["ex"],
                      "gpu_counts": g["counts"], "gateway": g["gateway"], "rel": rel,
                      "steps": [r["steps"] for r in g["resp"]],
                      "speeds": [r["speed"] for r in g["resp"]],
                      "again": again.counts().to_dict()}))


if __name__ == "__main__":
    main()
