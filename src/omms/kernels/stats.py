"""Statistics of a time-series column in one pass, for the metrics of every run.

A batch computes some thirty metrics per run (omms.analysis); on 23,000 samples the
numpy expressions for them cost as much as a third of the run itself. These kernels
read each column once.
"""
from __future__ import annotations

import math

import numpy as np

from . import kernel

__all__ = ["summary", "moving_average_maxabs"]


@kernel
def summary(x, after: int, peak_end: int, fraction: float):
    """``(max |x|, max |x[after:]|, rms x[after:], settle)`` of a column ``x``.

    ``settle`` is the last index where ``|x|`` exceeds ``fraction`` times
    ``max |x[:peak_end]|`` (-1 if it never does); NaN in ``x`` makes each maximum and
    root-mean-square NaN, as numpy's would be; an empty ``x[after:]`` gives NaN.
    """
    n = x.shape[0]
    m_all = 0.0
    m_after = 0.0
    m_peak = 0.0
    ss = 0.0
    nan_all = nan_after = nan_peak = False
    for i in range(n):
        v = x[i]
        a = abs(v)
        if v != v:
            nan_all = True
            if i >= after:
                nan_after = True
            if i < peak_end:
                nan_peak = True
            continue
        if a > m_all:
            m_all = a
        if i < peak_end and a > m_peak:
            m_peak = a
        if i >= after:
            if a > m_after:
                m_after = a
            ss += v * v
    count = n - after
    rms = math.sqrt(ss / count) if count > 0 else math.nan
    if nan_after:
        rms = math.nan
    if count <= 0 or nan_after:
        m_after = math.nan
    if nan_all or n == 0:
        m_all = math.nan
    settle = -1
    if not nan_peak:
        band = fraction * m_peak
        for i in range(n - 1, -1, -1):
            if abs(x[i]) > band:
                settle = i
                break
    return m_all, m_after, rms, settle


@kernel
def moving_average_maxabs(x, n: int, start: int) -> float:
    """``max |ma[start:]|`` of the centred moving average ``ma`` of ``x`` over ``n`` samples.

    The average at sample i is over ``[i - n//2, i - n//2 + n)`` clipped to the column, as
    omms.analysis.moving_average; NaN if ``x[start:]`` is empty.
    """
    size = x.shape[0]
    if start >= size:
        return math.nan
    c = np.empty(size + 1)
    c[0] = 0.0
    acc = 0.0
    for i in range(size):
        acc += x[i]
        c[i + 1] = acc
    best = 0.0
    for i in range(start, size):
        lo = min(max(i - n // 2, 0), size)
        hi = min(max(i - n // 2 + n, 0), size)
        v = abs((c[hi] - c[lo]) / (hi - lo))
        if v != v:
            return math.nan
        if v > best:
            best = v
    return best
