"""Fixed-size 3x3 linear algebra written out, for the hot path.

General solvers (LAPACK through ``numpy.linalg``) cost far more than the
arithmetic for a 3x3 system, in Python and in compiled code alike.

Each operation comes in two forms.  The array form (``matvec3``, ...) takes
and returns numpy arrays.  The tuple form (``matvec3_t``, ...) takes a matrix
as a row-major 9-tuple ``(a00, a01, a02, a10, ..., a22)`` and vectors as
3-tuples, and returns a tuple: it allocates nothing, so compiled code keeps
the numbers in registers.  The array forms call the tuple forms, so both give
the same bits.
"""
from __future__ import annotations

import numpy as np

__all__ = ["matvec3", "mattvec3", "solve3", "det3", "matvec3_t", "mattvec3_t", "solve3_t",
           "mat9", "vec3", "row3", "array3", "array33", "put3", "put3s", "add3", "sub3", "mul3",
           "scale3", "div3"]


def mat9(A: np.ndarray):
    """A 3x3 array as a row-major 9-tuple."""
    return (A[0, 0], A[0, 1], A[0, 2], A[1, 0], A[1, 1], A[1, 2], A[2, 0], A[2, 1], A[2, 2])


def vec3(a: np.ndarray, i0: int = 0):
    """``(a[i0], a[i0 + 1], a[i0 + 2])``: three entries of an array as a tuple (no copy)."""
    return (a[i0], a[i0 + 1], a[i0 + 2])


def row3(A: np.ndarray, i: int, j0: int = 0):
    """``(A[i, j0], A[i, j0 + 1], A[i, j0 + 2])``: three entries of row ``i`` of a 2-D array."""
    return (A[i, j0], A[i, j0 + 1], A[i, j0 + 2])


def put3(out: np.ndarray, i0: int, v) -> None:
    """``out[i0:i0 + 3] = v`` for a 3-tuple ``v``."""
    out[i0], out[i0 + 1], out[i0 + 2] = v[0], v[1], v[2]


def put3s(out: np.ndarray, i0: int, vs) -> None:
    """Write the 3-tuples of the tuple ``vs`` one after the other into ``out``, from ``i0``."""
    for j in range(len(vs)):
        put3(out, i0 + 3 * j, vs[j])


def add3(a, b):
    """``a + b`` for 3-tuples."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def sub3(a, b):
    """``a - b`` for 3-tuples."""
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def mul3(a, b):
    """Element-wise ``a * b`` for 3-tuples."""
    return (a[0] * b[0], a[1] * b[1], a[2] * b[2])


def scale3(a, s: float):
    """``a * s`` for a 3-tuple and a scalar."""
    return (a[0] * s, a[1] * s, a[2] * s)


def div3(a, s: float):
    """``a / s`` for a 3-tuple and a scalar."""
    return (a[0] / s, a[1] / s, a[2] / s)


def array3(v) -> np.ndarray:
    """A 3-tuple as a new (3,) array."""
    out = np.empty(3)
    out[0], out[1], out[2] = v[0], v[1], v[2]
    return out


def array33(A) -> np.ndarray:
    """A row-major 9-tuple as a new (3, 3) array."""
    out = np.empty((3, 3))
    for i in range(3):
        out[i, 0], out[i, 1], out[i, 2] = A[3 * i], A[3 * i + 1], A[3 * i + 2]
    return out


def matvec3_t(A, x):
    """``A @ x`` in tuple form (9-tuple ``A``, 3-tuple ``x``)."""
    return (A[0] * x[0] + A[1] * x[1] + A[2] * x[2],
            A[3] * x[0] + A[4] * x[1] + A[5] * x[2],
            A[6] * x[0] + A[7] * x[1] + A[8] * x[2])


def mattvec3_t(A, x):
    """``A.T @ x`` in tuple form (9-tuple ``A``, 3-tuple ``x``)."""
    return (A[0] * x[0] + A[3] * x[1] + A[6] * x[2],
            A[1] * x[0] + A[4] * x[1] + A[7] * x[2],
            A[2] * x[0] + A[5] * x[1] + A[8] * x[2])


def solve3_t(A, b):
    """Solution of ``A x = b`` in tuple form, by the adjugate (Cramer's rule).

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


def matvec3(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``A @ x`` for a 3x3 matrix and a 3-vector."""
    return array3(matvec3_t(mat9(A), vec3(x)))


def mattvec3(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``A.T @ x`` for a 3x3 matrix and a 3-vector."""
    return array3(mattvec3_t(mat9(A), vec3(x)))


def det3(A: np.ndarray) -> float:
    """Determinant of a 3x3 matrix."""
    return (A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1])
            - A[0, 1] * (A[1, 0] * A[2, 2] - A[1, 2] * A[2, 0])
            + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]))


def solve3(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solution of ``A x = b`` for a 3x3 matrix by the adjugate (Cramer's rule).

    A singular ``A`` gives non-finite values, which the simulation loop detects.
    """
    return array3(solve3_t(mat9(A), vec3(b)))
