"""Compiled (numba) numerical steps of :class:`rollwalk.wbc.hqp.CascadeSolver`.

Why this module exists: a cascade level is a handful of tiny dense operations (a pivoted QR of a
(12, 22) matrix, a few (24, 12) products, a triangular solve), and done as NumPy/LAPACK calls
from Python each costs more in call overhead than in arithmetic (~20 calls a level, about 70 µs of
a 180 µs WBC tick). Here each level is one compiled call. The mathematics is that of the Python
cascade it replaced (same factorisations, same rank rule, same acceptance test); only the
rounding differs (a Householder QR written out instead of LAPACK's ``dgeqp3``), by ~1e-12
relative on the controller's problems.

Functions are compiled on first use and cached on disk (``cache=True``); importing this module
is what pulls in numba, so :mod:`rollwalk.wbc.hqp` imports it lazily, when a
:class:`~rollwalk.wbc.hqp.CascadeSolver` is made (which calls :func:`warm_up`).

Notation as in :mod:`rollwalk.wbc.hqp`: ``ξ = x + N z`` with ``N`` (n, nz) an orthonormal basis
of the freedom the higher levels leave; a level is ``min ‖A ξ − b‖²`` over ``z``.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
from numba import njit

# status of :func:`least_squares_level`
ACCEPTED = 1  # the unconstrained optimum meets the hard inequalities: the level is solved
NEEDS_QP = 0  # numerical failure or a hard inequality violated: solve the level as a QP

# reassociated sums (so that LLVM vectorises the dot products) and fused multiply-adds; not the
# "no NaN/inf" assumptions, which would break the NaN test of the acceptance check
_FASTMATH = {"reassoc", "contract"}


@njit(cache=True, fastmath=_FASTMATH)
def pivoted_qr(B, rank_tol):
    """Column-pivoted Householder QR of ``Bᵀ`` (B (m, n), C order): ``Bᵀ[:, p] = Q R``, the
    largest remaining column first, as LAPACK's ``dgeqp3``; rank-revealing thanks to the
    pivoting. It works on the rows of ``B`` (the columns of ``Bᵀ``, contiguous).

    Returns ``(R, V, tau, p, rank)``: ``R`` (k, m) upper trapezoidal, ``k = min(m, n)``; the
    reflectors ``H_j = I − τ_j v_j v_jᵀ`` have ``v_j = V[j]`` (zero before entry ``j``, one at
    it) and ``Q = H_0 H_1 … H_{k−1}``; ``rank`` counts the ``|R_jj|`` above
    ``rank_tol · max(|R_00|, 1e-300)``.
    """
    m, n = B.shape
    k = min(m, n)
    W = B.copy()  # row c ends as column c of R
    V = np.zeros((k, n))
    tau = np.zeros(k)
    perm = np.arange(m)
    # partial row norms, downdated after each step and recomputed where that would lose
    # accuracy (LAPACK's dlaqp2 rule); `exact` holds each norm as last computed
    norms = np.empty(m)
    for c in range(m):
        s = 0.0
        for i in range(n):
            s += W[c, i] * W[c, i]
        norms[c] = np.sqrt(s)
    exact = norms.copy()
    tol = np.sqrt(np.finfo(np.float64).eps / 2.0)  # LAPACK: sqrt(dlamch("Epsilon")), eps/2
    for j in range(k):
        best = j
        for c in range(j + 1, m):
            if norms[c] > norms[best]:
                best = c
        if best != j:
            for i in range(n):
                W[j, i], W[best, i] = W[best, i], W[j, i]
            perm[j], perm[best] = perm[best], perm[j]
            norms[best], exact[best] = norms[j], exact[j]
        alpha = W[j, j]
        tail = 0.0  # Σ_{i>j} W_ji²
        for i in range(j + 1, n):
            tail += W[j, i] * W[j, i]
        V[j, j] = 1.0
        if tail != 0.0:  # else already triangular in this column: H_j = I (LAPACK's dlarfg too)
            beta = -np.sqrt(alpha * alpha + tail) if alpha >= 0.0 else np.sqrt(alpha * alpha + tail)
            tau[j] = (beta - alpha) / beta
            scale = 1.0 / (alpha - beta)
            for i in range(j + 1, n):
                V[j, i] = W[j, i] * scale
                W[j, i] = 0.0
            W[j, j] = beta
            for c in range(j + 1, m):  # the other rows: W[c, j:] −= τ (W[c, j:] · v) v
                s = W[c, j]
                for i in range(j + 1, n):
                    s += V[j, i] * W[c, i]
                s *= tau[j]
                W[c, j] -= s
                for i in range(j + 1, n):
                    W[c, i] -= s * V[j, i]
        _downdate_norms(W, norms, exact, j, tol)
    rank = 0
    if k:
        threshold = rank_tol * max(abs(W[0, 0]), 1e-300)
        for j in range(k):
            if abs(W[j, j]) > threshold:
                rank += 1
    return np.ascontiguousarray(W[:, :k].T), V, tau, perm, rank


@njit(cache=True, fastmath=_FASTMATH)
def _downdate_norms(W, norms, exact, j, tol):
    """The norms of ``W[c, j + 1:]`` for the rows ``c > j`` after step ``j`` of :func:`pivoted_qr`."""
    m, n = W.shape
    for c in range(j + 1, m):
        if norms[c] == 0.0:
            continue
        ratio = abs(W[c, j]) / norms[c]
        shrink = max(0.0, (1.0 - ratio) * (1.0 + ratio))
        if shrink * (norms[c] / exact[c]) ** 2 <= tol:
            s = 0.0
            for i in range(j + 1, n):
                s += W[c, i] * W[c, i]
            norms[c] = exact[c] = np.sqrt(s)
        else:
            norms[c] *= np.sqrt(shrink)


@njit(cache=True, fastmath=_FASTMATH)
def _apply_q(V, tau, y):
    """``Q y`` (y (n,), overwritten) for ``Q = H_0 … H_{k−1}`` of :func:`pivoted_qr`."""
    n = y.shape[0]
    for j in range(V.shape[0] - 1, -1, -1):
        if tau[j] == 0.0:
            continue
        s = 0.0
        for i in range(j, n):
            s += V[j, i] * y[i]
        s *= tau[j]
        for i in range(j, n):
            y[i] -= s * V[j, i]
    return y


@njit(cache=True, fastmath=_FASTMATH)
def _trailing_q(V, tau, n, rank):
    """``Q[:, rank:]`` (n, n − rank), C order: the nullspace basis of :func:`pivoted_qr`,
    ``H_0 (H_1 (… H_{k−1} E))`` with ``E = [0; I]``, each reflector applied to all columns at once
    (row-wise, contiguous: faster than column by column on these small sizes)."""
    width = n - rank
    Q = np.zeros((n, width))
    for t in range(width):
        Q[rank + t, t] = 1.0
    w = np.empty(width)
    for j in range(V.shape[0] - 1, -1, -1):
        if tau[j] == 0.0:
            continue
        w[:] = 0.0
        for i in range(j, n):
            vi = V[j, i]
            for t in range(width):
                w[t] += vi * Q[i, t]
        for i in range(j, n):
            f = tau[j] * V[j, i]
            for t in range(width):
                Q[i, t] -= f * w[t]
    return Q


@njit(cache=True, fastmath=_FASTMATH)
def _cholesky_solve(H, f):
    """``(H⁻¹ f, L, ok)`` for symmetric ``H`` (s, s) by Cholesky ``H = L Lᵀ``; ``ok`` is False
    when ``H`` is not numerically positive definite."""
    s = H.shape[0]
    L = np.zeros((s, s))
    for j in range(s):
        d = H[j, j]
        for p in range(j):
            d -= L[j, p] * L[j, p]
        if not d > 0.0:
            return f, L, False
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, s):
            t = H[i, j]
            for p in range(j):
                t -= L[i, p] * L[j, p]
            L[i, j] = t / L[j, j]
    y = f.copy()
    for i in range(s):  # L y = f
        for p in range(i):
            y[i] -= L[i, p] * y[p]
        y[i] /= L[i, i]
    for i in range(s - 1, -1, -1):  # Lᵀ z = y
        for p in range(i + 1, s):
            y[i] -= L[p, i] * y[p]
        y[i] /= L[i, i]
    return y, L, True


@njit(cache=True, fastmath=_FASTMATH)
def _forward_solve(R, rhs):
    """``y`` with ``R[:s, :s]ᵀ y = rhs``, ``s = len(rhs)`` (``R`` upper triangular there)."""
    s = rhs.shape[0]
    y = rhs.copy()
    for i in range(s):
        for p in range(i):
            y[i] -= R[p, i] * y[p]
        y[i] /= R[i, i]
    return y


@njit(cache=True)
def _put_head(y, head):
    """``y[:len(head)] = head``, as a loop: numba compiles a slice assignment from an array
    with a shape-mismatch error path whose message formatting took ~3 s to compile per call
    site (a third of this module's first compilation)."""
    for i in range(head.shape[0]):
        y[i] = head[i]


@njit(cache=True, fastmath=_FASTMATH)
def equality_nullspace(A0, b0, rank_tol):
    """Level 0: ``ξ = x + N z`` describes ``{ξ : A₀ ξ = b₀}`` (A₀ (m₀, n)).

    From ``A₀ᵀ[:, p] = Q R`` with rank ρ: ``x = Q₁ R₁⁻ᵀ b₀[p₁]`` (least norm), ``N = Q₂``.
    Returns ``(x (n,), N (n, n − ρ), ρ, ‖A₀ x − b₀‖²)``; the residual is computed only when
    ``ρ < m₀`` (redundant rows, which must be consistent), else it is 0.
    """
    m0, n = A0.shape
    R, V, tau, perm, rank = pivoted_qr(A0, rank_tol)
    rhs = np.empty(rank)
    for i in range(rank):
        rhs[i] = b0[perm[i]]
    y = np.zeros(n)
    _put_head(y, _forward_solve(R, rhs))
    x = _apply_q(V, tau, y)
    residual2 = 0.0
    if rank < m0:
        res = A0 @ x - b0
        residual2 = res @ res
    return x, _trailing_q(V, tau, n, rank), rank, residual2


@njit(cache=True, fastmath=_FASTMATH)
def _least_squares_qr(R, V, tau, perm, rank, r):
    """The least-norm minimiser of ``‖AN z − r‖²`` from ``ANᵀ[:, p] = Q R`` (rank ρ, AN (m, nz),
    :func:`pivoted_qr` of ``AN``): ``z = Q₁ y``, ``AN[p] z = R₁ᵀ y`` with ``R₁ = R[:ρ]`` (ρ, m)
    of full row rank, so ``y = R₁⁻ᵀ r[p]`` when ``ρ = m`` and ``(R₁ R₁ᵀ) y = R₁ r[p]``
    otherwise. Returns ``(z, ok)``."""
    m = r.shape[0]
    nz = V.shape[1]
    y = np.zeros(nz)
    if rank == 0:
        return y, True
    rp = np.empty(m)
    for i in range(m):
        rp[i] = r[perm[i]]
    if rank == m:
        _put_head(y, _forward_solve(R, rp))
    else:
        R1 = np.ascontiguousarray(R[:rank])  # (ρ, m), zero below the diagonal
        y1, _, ok = _cholesky_solve(R1 @ R1.T, R1 @ rp)
        if not ok:
            return y, False
        _put_head(y, y1)
    return _apply_q(V, tau, y), True


@njit(cache=True, fastmath=_FASTMATH)
def least_squares_level(A, b, x, N, last, rank_tol, hard_C, hard_upper, hard_lower, hard_tol):
    """One level without inequality tasks: the unconstrained optimum, kept if it meets the hard
    inequalities ``hard_lower ≤ hard_C ξ ≤ hard_upper`` (then it minimises the constrained level
    too, up to ``hard_tol``), and the freedom it leaves.

    Full column rank at the last level: normal equations (Cholesky, with the rank test
    ``min L_ii > 1e-6 max L_ii``), one free direction: plain division; otherwise (and at every
    level that passes a nullspace on, which needs the factorisation anyway) the pivoted QR of
    ``ANᵀ``, whose ``Q[:, ρ:]`` gives the next ``N ← N Q₂``.

    Returns ``(status, x_next, N_next, cost, AN, r)``: ``status`` :data:`ACCEPTED` or
    :data:`NEEDS_QP` (then ``x_next, N_next`` are ``x, N`` and the caller solves the level as a
    QP from ``AN = A N`` (m, nz) and ``r = b − A x``); ``cost = ‖A x_next − b‖²``.
    """
    AN = A @ N
    r = b - A @ x
    m, nz = AN.shape
    N_next = N
    ok = True
    if m == 0:
        z = np.zeros(nz)
    elif not last:
        R, V, tau, perm, rank = pivoted_qr(AN, rank_tol)
        z, ok = _least_squares_qr(R, V, tau, perm, rank, r)
        N_next = N @ _trailing_q(V, tau, nz, rank)
    else:
        solved = False
        if nz == 1:
            h = 0.0
            f = 0.0
            for i in range(m):
                h += AN[i, 0] * AN[i, 0]
                f += AN[i, 0] * r[i]
            if h > 0.0:  # the 1 × 1 Cholesky factor exists; its rank test always passes
                z = np.array([f / h])
                solved = True
        elif m >= nz:
            ANt = np.ascontiguousarray(AN.T)
            z, L, chol = _cholesky_solve(ANt @ AN, ANt @ r)
            if chol:
                d = np.diag(L)
                solved = d.min() > 1e-6 * d.max()
        if not solved:
            R, V, tau, perm, rank = pivoted_qr(AN, rank_tol)
            z, ok = _least_squares_qr(R, V, tau, perm, rank, r)
    if not ok:
        return NEEDS_QP, x, N, 0.0, AN, r
    x_next = x + N @ z
    if hard_C.shape[0]:
        y = hard_C @ x_next
        for i in range(y.shape[0]):
            if y[i] > hard_upper[i] + hard_tol or y[i] < hard_lower[i] - hard_tol or y[i] != y[i]:
                return NEEDS_QP, x, N, 0.0, AN, r
    e = A @ x_next - b
    return ACCEPTED, x_next, N_next, e @ e, AN, r


@njit(cache=True, fastmath=_FASTMATH)
def eliminate(AN, N, rank_tol):
    """``N Q₂``: the part of ``N`` (n, nz) that leaves ``AN`` (m, nz) unchanged (``Q₂`` from the
    pivoted QR of ``ANᵀ``), after a level solved as a QP."""
    _, V, tau, _, rank = pivoted_qr(AN, rank_tol)
    return N @ _trailing_q(V, tau, AN.shape[1], rank)


def warm_up() -> None:
    """Compile the kernels, or load them from numba's disk cache, for the array types the
    cascade passes (float64, C order), so that the first control tick does not pay for it
    (~0.5 s from the cache, ~9 s CPU for a first compilation). A compilation started by
    :func:`compile_in_background` is waited for first, then loaded from the cache."""
    _wait_for_background()
    A = np.eye(2, 3)
    b = np.zeros(2)
    x, N, _, _ = equality_nullspace(A, b, 1e-9)
    for last in (False, True):
        least_squares_level(A, b, x, N, last, 1e-9, A, b, b, 1e-9)
    eliminate(A @ N, N, 1e-9)


_background: subprocess.Popen | None = None  # the child process compiling the kernels, if any


def _in_disk_cache() -> bool:
    """Whether numba's disk cache has an index for each kernel :func:`warm_up` calls (numba's
    own cache files; on numba internals this does not know, True: nothing is started)."""
    try:
        return all(
            os.path.exists(kernel._cache._cache_file._index_path)
            for kernel in (equality_nullspace, least_squares_level, eliminate)
        )
    except AttributeError:  # pragma: no cover - another numba version's internals
        return True


def compile_in_background() -> bool:
    """On the first run after an install (the kernels not in numba's disk cache yet): compile
    them in a child process, into the same cache, while the caller compiles the other kernels
    (the estimator's, the simulator's, the configuration's); :func:`warm_up` waits for it and
    loads the result. This module is about half of the first run's compilation: with a free
    second core the two halves compile side by side. Returns whether a child was started."""
    global _background
    if _background is not None or _in_disk_cache():
        return False
    # this file (the same path: numba's cache is keyed by it and the function names) run as the
    # module it is, without the rollwalk.wbc package's imports (Pinocchio and the rest: ~1.4 s)
    script = (
        "import importlib.util, sys\n"
        f"spec = importlib.util.spec_from_file_location({__name__!r}, {__file__!r})\n"
        "module = importlib.util.module_from_spec(spec)\n"
        "sys.modules[spec.name] = module\n"
        "spec.loader.exec_module(module)\n"
        "module.warm_up()\n"
    )
    try:
        _background = subprocess.Popen(
            [sys.executable, "-c", script],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    except OSError:  # no child process: warm_up compiles in this one, as without it
        return False
    return True


def _wait_for_background() -> None:
    global _background
    if _background is not None:
        child, _background = _background, None
        child.wait()  # whatever its outcome, warm_up then loads the cache or compiles
