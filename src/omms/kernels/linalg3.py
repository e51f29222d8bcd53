"""Fixed-size 3x3 linear algebra on tuples, written out.

A matrix is a row-major 9-tuple ``(a00, a01, a02, a10, ..., a22)``, a vector a
3-tuple. Tuples are values: compiled code keeps them in registers and never
allocates or reference-counts them, and a general solver (LAPACK) would cost far
more than the arithmetic of a 3x3 system.
"""
from __future__ import annotations

from . import kernel

__all__ = ["add3", "sub3", "mul3", "scale3", "div3", "matvec3", "mattvec3", "solve3", "row3"]


@kernel
def row3(A, i: int, j0: int = 0):
    """``(A[i, j0], A[i, j0 + 1], A[i, j0 + 2])``: three entries of row ``i`` of a 2-D array."""
    return (A[i, j0], A[i, j0 + 1], A[i, j0 + 2])


@kernel
def add3(a, b):
    """``a + b`` for 3-tuples."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@kernel
def sub3(a, b):
    """``a - b`` for 3-tuples."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel
def mul3(a, b):
    """Element-wise ``a * b`` for 3-tuples."""
    return (a[0] * b[0], a[1] * b[1], a[2] * b[2])


@kernel
def scale3(a, s: float):
    """``a * s`` for a 3-tuple and a scalar."""
    return (a[0] * s, a[1] * s, a[2] * s)


@kernel
def div3(a, s: float):
    """``a / s`` for a 3-tuple and a scalar."""
    return (a[0] / s, a[1] / s, a[2] / s)


@kernel
def matvec3(A, x):
    """``A @ x`` (9-tuple ``A``, 3-tuple ``x``)."""
    return (A[0] * x[0] + A[1] * x[1] + A[2] * x[2],
            A[3] * x[0] + A[4] * x[1] + A[5] * x[2],
            A[6] * x[0] + A[7] * x[1] + A[8] * x[2])


@kernel
def mattvec3(A, x):
    """``A.T @ x`` (9-tuple ``A``, 3-tuple ``x``)."""
    return (A[0] * x[0] + A[3] * x[1] + A[6] * x[2],
            A[1] * x[0] + A[4] * x[1] + A[7] * x[2],
            A[2] * x[0] + A[5] * x[1] + A[8] * x[2])


@kernel
def solve3(A, b):
    """Solution of ``A x = b`` by the adjugate (Cramer's rule).

    A singular ``A`` gives non-finite values, which the simulation loop detects.
    """
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = A
    c00 = a11 * a22 - a12 * a21
    c01 = a12 * a20 - a10 * a22
    c02 = a10 * a21 - a11 * a20
    det = a00 * c00 + a01 * c01 + a02 * c02
    c10 = a02 * a21 - a01 * a22
    c11 = a00 * a22 - a02 * a20
    c12 = a01 * a20 - a00 * a21
    c20 = a01 * a12 - a02 * a11
    c21 = a02 * a10 - a00 * a12
    c22 = a00 * a11 - a01 * a10
    inv = 1.0 / det
    return ((c00 * b[0] + c10 * b[1] + c20 * b[2]) * inv,
            (c01 * b[0] + c11 * b[1] + c21 * b[2]) * inv,
            (c02 * b[0] + c12 * b[1] + c22 * b[2]) * inv)
