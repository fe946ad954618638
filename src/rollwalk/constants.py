"""Physical constants and the names shared across layers (the lowest layer: imports nothing)."""

from __future__ import annotations

import os

GRAVITY = 9.81  # g [m/s²], standard gravity as both simulators are configured
SIMULATORS = ("mujoco", "pybullet")  # the physics backends, in --sim order (default first)
SIDES = ("left", "right")  # wheel/leg order of every (2, …) array: row 0 left, row 1 right

# Numerical libraries' thread pools, one thread each (the CLI sets these before NumPy loads, and
# so does each sweep worker, rollwalk.runs): the controller's matrices are small, and a
# multi-threaded OpenBLAS sums in another order, so the same run in the CLI and in a sweep's
# worker differed in the last bits, which a marginal run amplifies (measured: PyBullet
# hybrid-obstacle at 1.5 m/s, the box at 8 m on the right: passed alone, fell at 5.23 s in a
# sweep; with one thread alone it fell at 5.23 s too).
SINGLE_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS")


def default_to_single_threaded_math() -> None:
    """Set each of :data:`SINGLE_THREAD_VARIABLES` to 1 unless the user set it: call before NumPy
    loads (the CLI and the test suite do; the sweep's workers get them from ``rollwalk.runs``)."""
    for name in SINGLE_THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
