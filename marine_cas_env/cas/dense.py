"""Dense linear algebra of the panel method whose result does not depend on the BLAS thread count.

OpenBLAS splits a matrix-vector product over threads once ``rows x cols >= 9216``, a
matrix-matrix product once ``m n k >= 262144`` and an LU factorisation once ``n^2 >= 10000``,
and the split changes the order of the floating-point sums: the same process gives results that
differ in the last bits with ``OMP_NUM_THREADS=1`` (which Ray sets in its workers) and without.
The CAS amplifies such bits into different manoeuvres (docs/reliability.md, "Thread-count
independence").

The functions here give the same answer whatever the thread settings:

* the products and the solve (:func:`matvec`, :func:`matmul`, :func:`mat_n2`, :func:`outer2`,
  :func:`dot2`, :func:`solve`) call BLAS / LAPACK with its thread count set to 1 for the call
  (through ``threadpoolctl``; restored afterwards), which is also the fastest setting at these
  sizes and gives the same bits as a process started with ``OPENBLAS_NUM_THREADS=1``. Calls
  below :data:`BLAS_SINGLE_THREAD_SIZE` run on one thread anyway and skip the switch.
  Where ``threadpoolctl`` finds no BLAS it can control, they fall back to numpy element-wise
  kernels (row sums, a Gaussian elimination with partial pivoting), which run on one thread in
  a fixed order.

Switching the thread count is process-wide: do not run these from several Python threads at
once while another thread relies on a multi-threaded BLAS.

Functions:
    outer2: ``a @ b.T`` for ``a`` (n, 2), ``b`` (m, 2).
    dot2: ``a @ v`` for ``a`` (n, 2), ``v`` (2,).
    matvec: ``A @ x`` for ``A`` (P, N), ``x`` (N,).
    mat_n2: ``A @ B`` for ``A`` (P, N), ``B`` (N, 2).
    matmul: ``A @ B`` (2-D).
    solve: ``A X = B``.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

BLAS_SINGLE_THREAD_SIZE = 8192
"""Products with ``P N K`` below this always run on one BLAS thread (under every OpenBLAS
threshold above, including gemm calls that OpenBLAS forwards to gemv)."""

_BLAS: list[Any] | None = None  # threadpoolctl's BLAS controllers, found on first use


def _blas_controllers() -> list[Any]:
    global _BLAS
    if _BLAS is None:
        try:
            from threadpoolctl import ThreadpoolController

            _BLAS = list(ThreadpoolController().select(user_api="blas").lib_controllers)
        except Exception:  # pragma: no cover - no threadpoolctl or an unknown BLAS
            _BLAS = []
    return _BLAS


def has_thread_control() -> bool:
    """Whether BLAS calls here run with a controlled thread count (else numpy kernels are used)."""
    return bool(_blas_controllers())


@contextlib.contextmanager
def one_blas_thread() -> Iterator[None]:
    """Run the block with every BLAS library of the process on one thread, then restore."""
    libs = _blas_controllers()
    saved = [lib.get_num_threads() for lib in libs]
    try:
        for lib, n in zip(libs, saved, strict=True):
            if n != 1:
                lib.set_num_threads(1)
        yield
    finally:
        for lib, n in zip(libs, saved, strict=True):
            if n != 1:
                lib.set_num_threads(n)


def outer2(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a @ b.T`` (n, m) for ``a`` (n, 2) and ``b`` (m, 2), through :func:`matmul`."""
    return matmul(a, b.T)


def dot2(a: FloatArray, v: FloatArray) -> FloatArray:
    """``a @ v`` (n,) for ``a`` (n, 2) and ``v`` (2,), through :func:`matvec`."""
    return matvec(a, v)


def matvec(a: FloatArray, x: FloatArray) -> FloatArray:
    """``A @ x`` (P,) for ``A`` (P, N) and ``x`` (N,): ``sum_j A_ij x_j``, on one BLAS thread.

    Without thread control: numpy's row sums of ``A * x`` (a pairwise reduction along each
    contiguous row, one thread, the same order in every process).
    """
    if a.shape[0] * a.shape[1] < BLAS_SINGLE_THREAD_SIZE:
        return a @ x
    if has_thread_control():
        with one_blas_thread():
            return a @ x
    return np.multiply(a, x[None, :]).sum(axis=1)


def mat_n2(a: FloatArray, b: FloatArray) -> FloatArray:
    """``A @ B`` (P, 2) for ``A`` (P, N) and ``B`` (N, 2); see :func:`matmul`."""
    return matmul(a, b)


def matmul(a: FloatArray, b: FloatArray) -> FloatArray:
    """``A @ B`` for ``A`` (P, N) and ``B`` (N, K), on one BLAS thread.

    BLAS directly when ``P N K <`` :data:`BLAS_SINGLE_THREAD_SIZE` (fast for one point);
    without thread control, column by column with :func:`matvec`'s row sums.
    """
    if a.shape[0] * a.shape[1] * b.shape[1] < BLAS_SINGLE_THREAD_SIZE:
        return a @ b
    if has_thread_control():
        with one_blas_thread():
            return a @ b
    out = np.empty((a.shape[0], b.shape[1]))
    for k in range(b.shape[1]):
        out[:, k] = np.multiply(a, b[None, :, k]).sum(axis=1)
    return out


def solve(a: FloatArray, b: FloatArray) -> FloatArray:
    """Solve ``A X = B`` for square ``A`` (N, N) and ``B`` (N,) or (N, K).

    LAPACK's ``gesv`` (``numpy.linalg.solve``) on one thread; without thread control,
    :func:`eliminate`.

    Raises:
        numpy.linalg.LinAlgError: ``A`` is singular.
    """
    if has_thread_control():
        with one_blas_thread():
            return np.linalg.solve(a, b)
    return eliminate(a, b)


def eliminate(a: FloatArray, b: FloatArray) -> FloatArray:
    """Solve ``A X = B`` by Gaussian elimination with partial pivoting, in numpy element-wise ops.

    At step ``k`` the row of the largest ``|A_ik|`` at or below the diagonal is swapped up, then
    one rank-one update clears column ``k`` below the diagonal; back substitution follows.
    ``O(N^3 / 3)`` work in ``N`` numpy operations: thread-count independent, but about 100 times
    slower than single-threaded LAPACK at N = 150 (BENCHMARKS.md), hence only a fallback.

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
