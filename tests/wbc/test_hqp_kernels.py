"""The compiled cascade steps (rollwalk.wbc.hqp_kernels) against LAPACK/SciPy."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from rollwalk.wbc import hqp_kernels as K


def _q(V, tau, n):
    """The full ``Q`` of a :func:`pivoted_qr` result, column by column."""
    return np.column_stack([K._apply_q(V, tau, e.copy()) for e in np.eye(n)])


@pytest.mark.parametrize("shape", [(12, 24), (22, 12), (5, 5), (1, 7), (9, 1)])
@pytest.mark.parametrize("deficiency", [0, 1, 3])
def test_pivoted_qr_factorises_and_reveals_the_rank(shape, deficiency):
    rng = np.random.default_rng(sum(shape) + deficiency)
    m, n = shape
    rank = max(min(m, n) - deficiency, 0)
    B = rng.normal(size=(m, rank)) @ rng.normal(size=(rank, n))  # (m, n) of rank `rank`
    R, V, tau, perm, got_rank = K.pivoted_qr(B, 1e-9)
    Q = _q(V, tau, n)
    np.testing.assert_allclose(Q.T @ Q, np.eye(n), atol=1e-12)
    np.testing.assert_allclose(Q[:, : R.shape[0]] @ R, B.T[:, perm], atol=1e-10)
    np.testing.assert_array_equal(R, np.triu(R))
    assert got_rank == np.linalg.matrix_rank(B) == rank
    assert sorted(perm) == list(range(m))
    diag = np.abs(np.diag(R))
    assert np.all(diag[:-1] >= diag[1:] * (1 - 1e-12))  # pivoting: |R_jj| non-increasing
    # the nullspace basis, as the solver builds it
    N = K._trailing_q(V, tau, n, got_rank)
    np.testing.assert_allclose(N, Q[:, got_rank:], atol=1e-12)
    np.testing.assert_allclose(B @ N, 0.0, atol=1e-10)


def test_equality_nullspace_is_the_least_norm_solution_and_the_nullspace():
    rng = np.random.default_rng(1)
    A0 = rng.normal(size=(6, 15))
    A0 = np.vstack([A0, A0[:2] + A0[2:4]])  # two redundant, consistent rows
    b0 = A0 @ rng.normal(size=15)
    x, N, rank, residual2 = K.equality_nullspace(A0, b0, 1e-9)
    assert rank == 6 and N.shape == (15, 9)
    np.testing.assert_allclose(x, np.linalg.pinv(A0) @ b0, atol=1e-10)
    assert residual2 < 1e-20
    np.testing.assert_allclose(N.T @ N, np.eye(9), atol=1e-12)
    np.testing.assert_allclose(A0 @ N, 0.0, atol=1e-10)


@pytest.mark.parametrize("last", [False, True])
@pytest.mark.parametrize("rows", [3, 8, 20])
def test_least_squares_level_is_the_least_norm_minimiser(last, rows):
    rng = np.random.default_rng(rows + 10 * last)
    n, nz = 14, 8
    N = scipy.linalg.orth(rng.normal(size=(n, nz)))
    x = rng.normal(size=n)
    A = rng.normal(size=(rows, 5)) @ rng.normal(size=(5, n))  # rank 5: not full rank when rows > 5
    b = rng.normal(size=rows)
    no_hard = np.zeros((0, n))
    status, x_next, N_next, cost, AN, r = K.least_squares_level(
        A, b, x, N, last, 1e-9, no_hard, np.zeros(0), np.zeros(0), 1e-9
    )
    assert status == K.ACCEPTED
    z_ref = np.linalg.lstsq(A @ N, b - A @ x, rcond=None)[0]
    np.testing.assert_allclose(A @ x_next, A @ (x + N @ z_ref), atol=1e-9)
    assert cost == pytest.approx(float(np.sum((A @ x_next - b) ** 2)), rel=1e-12, abs=1e-12)
    if not last:  # the freedom passed on: orthonormal, inside N, and A-invariant
        assert N_next.shape == (n, nz - min(rows, 5))
        np.testing.assert_allclose(N_next.T @ N_next, np.eye(N_next.shape[1]), atol=1e-12)
        np.testing.assert_allclose(A @ N_next, 0.0, atol=1e-9)
        np.testing.assert_allclose(N @ (N.T @ N_next), N_next, atol=1e-12)
    # a hard inequality that the optimum violates sends the level to the QP
    C = (A @ N @ N.T)[:1]
    status, x_same, *_ = K.least_squares_level(
        A, b, x, N, last, 1e-9, C, C @ x_next - 1e-3, np.full(1, -1e30), 1e-9
    )
    assert status == K.NEEDS_QP and x_same is x


def test_eliminate_keeps_the_level_and_spans_the_rest():
    rng = np.random.default_rng(3)
    N = scipy.linalg.orth(rng.normal(size=(10, 6)))
    AN = rng.normal(size=(2, 6))
    N_next = K.eliminate(AN, N, 1e-9)
    assert N_next.shape == (10, 4)
    np.testing.assert_allclose(AN @ (N.T @ N_next), 0.0, atol=1e-12)
    np.testing.assert_allclose(N_next.T @ N_next, np.eye(4), atol=1e-12)


def test_a_ctrl_c_inside_a_kernel_is_a_keyboard_interrupt():
    """SIGINT while a compiled kernel runs surfaces from numba as a SystemError caused by the
    KeyboardInterrupt; the callers re-raise the interrupt (a closed loop then saves the run)."""
    import os
    import signal
    import threading
    import time

    from rollwalk.interrupts import reraise_interrupt
    from rollwalk.wbc.hqp import CascadeSolver, Equality, Inequality, Level, WeightedTask

    hidden = SystemError("CPUDispatcher(...) returned a result with an exception set")
    hidden.__cause__ = KeyboardInterrupt()
    with pytest.raises(KeyboardInterrupt):
        reraise_interrupt(hidden)
    deeper = SystemError("CPUDispatcher(...) returned a result with an exception set")
    deeper.__cause__ = SystemError("_numba_unpickle returned a result with an exception set")
    deeper.__cause__.__cause__ = KeyboardInterrupt()
    with pytest.raises(KeyboardInterrupt):
        reraise_interrupt(deeper)
    with pytest.raises(SystemError):
        reraise_interrupt(SystemError("something else"))

    rng = np.random.default_rng(4)
    n = 24
    A0, C0 = rng.normal(size=(12, n)), rng.normal(size=(22, n))
    levels = [
        Level(
            [
                WeightedTask("eq", Equality(A0, rng.normal(size=12))),
                WeightedTask("ineq", Inequality(C0, np.full(22, 1e6), np.full(22, -1e6))),
            ]
        ),
        Level([WeightedTask("l1", Equality(rng.normal(size=(22, n)), rng.normal(size=22)))]),
        Level([WeightedTask("l2", Equality(rng.normal(size=(28, n)), rng.normal(size=28)))]),
    ]
    solver = CascadeSolver()
    solver.solve(levels, n)  # compiled (or loaded from the cache) before any signal is sent
    # SIGINT every 0.3 s until one surfaces: one that lands in numba's own machinery can be
    # consumed there. The loop is bounded, so a lost interrupt fails instead of hanging CI, and
    # the handler raises once only (no stray KeyboardInterrupt after the test).
    stop = threading.Event()

    def handler(signum, frame):  # noqa: ANN001, ARG001
        if not stop.is_set():
            stop.set()
            raise KeyboardInterrupt

    def interrupt() -> None:
        while not stop.wait(0.3):
            os.kill(os.getpid(), signal.SIGINT)

    previous = signal.signal(signal.SIGINT, handler)
    sender = threading.Thread(target=interrupt, daemon=True)
    sender.start()
    deadline = time.monotonic() + 20.0
    try:
        with pytest.raises(KeyboardInterrupt):
            while time.monotonic() < deadline:  # until a signal lands, most likely in a kernel
                solver.solve(levels, n)
    finally:
        stop.set()
        sender.join()
        signal.signal(signal.SIGINT, previous)


def test_the_background_compilation_runs_only_on_a_cold_cache_and_warm_up_waits_for_it(monkeypatch):
    """Once the kernels are in the disk cache nothing is started; on a cold cache (simulated)
    the child process imports this same rollwalk and runs ``warm_up`` (here it loads the warm
    cache), and :func:`warm_up` waits for it."""
    K.warm_up()
    assert K._in_disk_cache() and not K.compile_in_background()
    monkeypatch.setattr(K, "_in_disk_cache", lambda: False)
    assert K.compile_in_background()
    child = K._background
    assert child is not None and not K.compile_in_background()  # one child at a time
    K.warm_up()
    assert K._background is None and child.returncode == 0
