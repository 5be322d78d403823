"""Dense linear algebra of the panel method whose result does not depend on the BLAS thread count.

OpenBLAS splits a matrix-vector product over threads once ``rows x cols >= 9216``, a
matrix-matrix product once ``m n k >= 262144`` and an LU factorisation once ``n^2 >= 10000``,
and the split changes the order of the floating-point sums: the same process gives results that
differ in the last bits with ``OMP_NUM_THREADS=1`` (which Ray sets in its workers) and without.
The CAS amplifies such bits into different manoeuvres. The functions here compute the same
quantities with numpy element-wise operations and reductions only, which run on one thread in a
fixed order, so a rollout is bit-identical whatever the thread settings (docs/reliability.md,
"Thread-count independence"). They are used where the panel method's sizes cross those
thresholds; products of a few fixed-size vectors stay as they are.

Functions:
    outer2: ``a @ b.T`` for ``a`` (n, 2), ``b`` (m, 2): ``a_x b_x^T + a_y b_y^T``.
    dot2: ``a @ v`` for ``a`` (n, 2), ``v`` (2,): ``a_x v_x + a_y v_y``.
    matvec: ``A @ x`` for ``A`` (P, N), ``x`` (N,): row sums of ``A * x``.
    mat_n2: ``A @ B`` for ``A`` (P, N), ``B`` (N, 2): two :func:`matvec`.
    matmul: ``A @ B`` (2-D); BLAS below :data:`BLAS_SINGLE_THREAD_SIZE`, :func:`matvec` above.
    solve: ``A X = B`` by Gaussian elimination with partial pivoting.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

BLAS_SINGLE_THREAD_SIZE = 8192
"""Products with ``P N K`` below this always run on one BLAS thread (under every OpenBLAS
threshold above, including gemm calls that OpenBLAS forwards to gemv), so they may use BLAS."""


def outer2(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a @ b.T`` (n, m) for ``a`` (n, 2) and ``b`` (m, 2), as ``a_x b_x^T + a_y b_y^T``."""
    out = a[:, 0:1] * b[None, :, 0]
    out += a[:, 1:2] * b[None, :, 1]
    return out


def dot2(a: FloatArray, v: FloatArray) -> FloatArray:
    """``a @ v`` (n,) for ``a`` (n, 2) and ``v`` (2,), as ``a_x v_x + a_y v_y``."""
    return a[:, 0] * v[0] + a[:, 1] * v[1]


def matvec(a: FloatArray, x: FloatArray) -> FloatArray:
    """``A @ x`` (P,) for ``A`` (P, N) and ``x`` (N,): ``sum_j A_ij x_j`` along each row.

    The row sums are numpy's pairwise reduction over the contiguous last axis: one thread, the
    same order in every process.
    """
    return np.multiply(a, x[None, :]).sum(axis=1)


def mat_n2(a: FloatArray, b: FloatArray) -> FloatArray:
    """``A @ B`` (P, 2) for ``A`` (P, N) and ``B`` (N, 2), column by column with :func:`matvec`."""
    out = np.empty((a.shape[0], 2))
    out[:, 0] = matvec(a, np.ascontiguousarray(b[:, 0]))
    out[:, 1] = matvec(a, np.ascontiguousarray(b[:, 1]))
    return out


def matmul(a: FloatArray, b: FloatArray) -> FloatArray:
    """``A @ B`` for ``A`` (P, N) and ``B`` (N, K): BLAS when ``P N K <`` :data:`BLAS_SINGLE_THREAD_SIZE`
    (fast for one point), otherwise column by column with :func:`matvec`."""
    if a.shape[0] * a.shape[1] * b.shape[1] < BLAS_SINGLE_THREAD_SIZE:
        return a @ b
    out = np.empty((a.shape[0], b.shape[1]))
    for k in range(b.shape[1]):
        out[:, k] = matvec(a, np.ascontiguousarray(b[:, k]))
    return out


def solve(a: FloatArray, b: FloatArray) -> FloatArray:
    """Solve ``A X = B`` for square ``A`` (N, N) and ``B`` (N,) or (N, K).

    Gaussian elimination with partial pivoting (the row of the largest ``|A_ik|`` at or below
    the diagonal is swapped up at step ``k``), then back substitution: ``O(N^3 / 3)`` element-wise
    work in ``N`` rank-one updates, each one numpy operation. The panel matrices of the CAS
    (diagonal 1/2, off-diagonal ``O(1 / 2 pi)``) are well conditioned, so this is as accurate
    as LAPACK's ``gesv``, and for the sizes met here (N up to a few hundred) about as fast on a
    loaded machine.

    Raises:
        numpy.linalg.LinAlgError: ``A`` is singular (a zero pivot).
    """
    m = np.array(a, dtype=float)  # working copy, C order
    n = m.shape[0]
    if m.ndim != 2 or m.shape[1] != n:
        raise ValueError(f"solve needs a square matrix, got shape {m.shape}")
    rhs = np.array(b, dtype=float)
    vector = rhs.ndim == 1
    if vector:
        rhs = rhs[:, None]
    if rhs.shape[0] != n:
        raise ValueError(f"solve: right-hand side has {rhs.shape[0]} rows, the matrix {n}")
    for k in range(n - 1):
        p = k + int(np.argmax(np.abs(m[k:, k])))
        if m[p, k] == 0.0:
            raise np.linalg.LinAlgError("Singular matrix")
        if p != k:
            m[[k, p]] = m[[p, k]]
            rhs[[k, p]] = rhs[[p, k]]
        factors = m[k + 1 :, k] / m[k, k]
        m[k + 1 :, k + 1 :] -= factors[:, None] * m[k, k + 1 :][None, :]
        rhs[k + 1 :] -= factors[:, None] * rhs[k][None, :]
    if m[n - 1, n - 1] == 0.0:
        raise np.linalg.LinAlgError("Singular matrix")
    x = np.empty_like(rhs)
    for k in range(n - 1, -1, -1):
        acc = rhs[k].copy()
        if k + 1 < n:
            acc -= (m[k, k + 1 :][:, None] * x[k + 1 :]).sum(axis=0)
        x[k] = acc / m[k, k]
    return x[:, 0] if vector else x
