"""The CUDA side of the batched backend, on a machine without a GPU.

- Under numba-cuda's simulator (``NUMBA_ENABLE_CUDASIM=1``, in a process of its own:
  the switch must precede the first import of ``numba.cuda``), the CUDA kernel itself
  runs: the cooperative grid with its barriers, the cell sort's atomics, sixteen threads
  striding over the spheres. Two replicas against the CPU engine, 150 steps with a pair
  and a wall contact opening and closing.
- Where NVVM and NVRTC are installed (``pip install demcal[gpu]``; ``-m slow``), the
  kernel compiles to PTX for an H100 (sm_90): the laws, contact helpers and integrator
  the CPU engine compiles are accepted by the CUDA target as they stand.
"""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parent
needs_numba_cuda = pytest.mark.skipif(importlib.util.find_spec("numba_cuda") is None,
                                      reason="numba-cuda is not installed")


@needs_numba_cuda
def test_the_cuda_kernel_under_the_simulator_matches_the_cpu_engine():
    env = dict(os.environ, NUMBA_ENABLE_CUDASIM="1")
    p = subprocess.run([sys.executable, str(HERE / "_batch_sim_case.py"), "150"], env=env,
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    r = json.loads(p.stdout.strip().splitlines()[-1])
    assert r["errors"] == []
    assert r["steps"] == r["ref_steps"] == [150, 150]
    assert r["pair_contacts"] == [1.0, 1.0] and r["wall_contacts"] == [1, 1]
    assert r["same_counts"]
    for what, rel in r["rel"].items():
        assert rel < 1e-12, what
    assert r["replicas_differ"] > 1e-3  # each replica had its own pair values


def _ptx_toolchain():
    """NVVM and NVRTC both loadable (numba-cuda needs the two to build the kernel: a
    machine with a system NVVM but no NVRTC cannot)."""
    if importlib.util.find_spec("numba_cuda") is None:
        return False
    try:
        from cuda.pathfinder import load_nvidia_dynamic_lib

        for lib in ("nvvm", "nvrtc"):
            load_nvidia_dynamic_lib(lib)
        return True
    except Exception:  # noqa: BLE001 - any failure to load them means: skip
        return False


@pytest.mark.slow  # about a minute of NVVM
@pytest.mark.skipif(not _ptx_toolchain(),
                    reason="NVVM and NVRTC are not installed (pip install 'demcal[gpu]')")
def test_the_kernel_compiles_to_ptx_for_an_h100():
    sys.path.insert(0, str(HERE))
    import test_batch as T

    from demcal.dem.batch import _cuda
    from demcal.dem.batch import pack as P

    sims = [T._sim(T._model(bodies=T.IMPACT)) for _ in range(2)]
    text, _ = _cuda.ptx(P.pack(sims, [(10, 1.0)] * 2), cc=(9, 0))
    assert ".target sm_90" in text
    assert ".entry" in text
    assert "sqrt.rn.f64" in text  # float64 throughout: the laws' square roots
    assert "atom.global.add" in text or "atom.add" in text  # the cell sort's counters
