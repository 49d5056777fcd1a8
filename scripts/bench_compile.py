"""The first-use cost of the compiled kernels: what a fresh install pays once (numba then
caches them on disk), each in a fresh process with an empty cache folder.

    python scripts/bench_compile.py

prints, per job, the seconds of its first run (compiling and running) and of a second run in
the same process (running only): a small Baxter-free map build of a Panda arm with
self-collision (voxel 0.1 m, 40 x 8 bins, 200,000 samples), the ray shooting of a pair of
grasps' wrench spaces, and a constrained and an unconstrained fusion of two small maps.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import textwrap

JOBS = {
    "map build (Panda arm, self-collision)": """
        from bimanual.reachability.build import build_map
        def job():
            build_map("two_pandas", "left", tempfile.mktemp(suffix=".h5"), voxel=0.1, directions=40, rolls=8,
                      samples=200_000, batch_size=100_000, self_collision=True)
    """,
    "ray shooting (a pair of grasps)": """
        import numpy as np
        from bimanual.grasp.contacts import ContactSet
        from bimanual.grasp.ray_batch import PackedSpaces, pair_q_alphas
        from bimanual.grasp.wrench_space import GraspWrenchSpace
        rng = np.random.default_rng(0)
        def space():
            directions = rng.normal(size=(4, 3))
            directions /= np.linalg.norm(directions, axis=1, keepdims=True)
            contacts = ContactSet.create(directions * 0.05, -directions, 0.5, force_limits=[10.0] * 4,
                                         actuators=np.arange(4))
            return GraspWrenchSpace(contacts, "U", 8)
        packed = PackedSpaces.of([space(), space()])
        def job():
            pair_q_alphas(packed, packed, np.array([[0, 1]]), [0, 0, 1, 0, 0, 0])
    """,
    "fusion (two small maps, both modes)": """
        import numpy as np
        from bimanual.reachability.build import build_map
        from bimanual.reachability.fusion import FusionMaps
        maps = [build_map("two_pandas", arm, tempfile.mktemp(suffix=".h5"), voxel=0.1, directions=40, rolls=8,
                          samples=100_000, batch_size=100_000, self_collision=False) for arm in ("left", "right")]
        pose = np.eye(4)
        pose[:3, 3] = [0.5, 0.0, 0.3]
        def job():
            fusion = FusionMaps(*maps)
            fusion.constrained_volumes(pose[None], pose[None])
            fusion.unconstrained_volumes(pose[None], pose[None])
    """,
}

RUNNER = """
import os, sys, tempfile, time
os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp()
{setup}
started = time.perf_counter()
job()
first = time.perf_counter() - started
started = time.perf_counter()
job()
print(first, time.perf_counter() - started)
"""


def main() -> None:
    for name, setup in JOBS.items():
        with tempfile.TemporaryDirectory():
            code = RUNNER.format(setup=textwrap.dedent(setup))
            result = subprocess.run([sys.executable, "-c", "import tempfile\n" + code], capture_output=True,
                                    text=True, check=True)
        first, again = map(float, result.stdout.split()[-2:])
        print(f"{name:40} first run {first:6.1f} s (compiling), second {again:6.2f} s")


if __name__ == "__main__":
    main()
