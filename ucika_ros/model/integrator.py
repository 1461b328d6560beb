"""Runge-Kutta-Fehlberg 4(5) (Fehlberg 1969), adaptive and fixed step.

The paper solves eqs. 23-26 with "Runge-Kutta Fehlberg" (Section 6). scipy has no
Fehlberg pair (its RK45 is Dormand-Prince), so the tableau is written here (NOTES.md
point 9). The 5th-order solution is propagated (local extrapolation) and the difference
to the embedded 4th-order one estimates the local error.

States are plain lists of floats: for an 8-state system this is several times faster
than numpy per step (benchmarks/bench_model.py).
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

__all__ = ["rkf45_step", "integrate_adaptive", "IntegrationError"]

# Fehlberg's coefficients.
_C = (0.0, 1 / 4, 3 / 8, 12 / 13, 1.0, 1 / 2)
_A = (
    (),
    (1 / 4,),
    (3 / 32, 9 / 32),
    (1932 / 2197, -7200 / 2197, 7296 / 2197),
    (439 / 216, -8.0, 3680 / 513, -845 / 4104),
    (-8 / 27, 2.0, -3544 / 2565, 1859 / 4104, -11 / 40),
)
_B5 = (16 / 135, 0.0, 6656 / 12825, 28561 / 56430, -9 / 50, 2 / 55)
_B4 = (25 / 216, 0.0, 1408 / 2565, 2197 / 4104, -1 / 5, 0.0)
_E = tuple(b5 - b4 for b5, b4 in zip(_B5, _B4))

Rhs = Callable[[float, Sequence[float]], Sequence[float]]


class IntegrationError(RuntimeError):
    """The integration cannot go on (non-finite state, step size underflow)."""


# Flat coefficients for the hot path.
_A21 = _A[1][0]
_A31, _A32 = _A[2]
_A41, _A42, _A43 = _A[3]
_A51, _A52, _A53, _A54 = _A[4]
_A61, _A62, _A63, _A64, _A65 = _A[5]
_B1, _, _B3, _B4, _B5_, _B6 = _B5
_E1, _, _E3, _E4, _E5, _E6 = _E
_C2, _C3, _C4, _C5, _C6 = _C[1:]


def rkf45_step(f: Rhs, t: float, y: list[float], h: float,
               k1: Sequence[float] | None = None) -> tuple[list[float], list[float]]:
    """One RKF45 step: (5th-order solution, error estimate y5 - y4). ``k1`` = f(t, y) if known."""
    if k1 is None:
        k1 = f(t, y)
    # Stage weights times h, bound once per step (this loop is the integrator's hot path).
    a21 = h * _A21
    a31, a32 = h * _A31, h * _A32
    a41, a42, a43 = h * _A41, h * _A42, h * _A43
    a51, a52, a53, a54 = h * _A51, h * _A52, h * _A53, h * _A54
    a61, a62, a63, a64, a65 = h * _A61, h * _A62, h * _A63, h * _A64, h * _A65
    k2 = f(t + _C2 * h, [yi + a21 * p1 for yi, p1 in zip(y, k1)])
    k3 = f(t + _C3 * h, [yi + a31 * p1 + a32 * p2 for yi, p1, p2 in zip(y, k1, k2)])
    k4 = f(t + _C4 * h, [yi + a41 * p1 + a42 * p2 + a43 * p3 for yi, p1, p2, p3 in zip(y, k1, k2, k3)])
    k5 = f(t + _C5 * h, [yi + a51 * p1 + a52 * p2 + a53 * p3 + a54 * p4
                         for yi, p1, p2, p3, p4 in zip(y, k1, k2, k3, k4)])
    k6 = f(t + _C6 * h, [yi + a61 * p1 + a62 * p2 + a63 * p3 + a64 * p4 + a65 * p5
                         for yi, p1, p2, p3, p4, p5 in zip(y, k1, k2, k3, k4, k5)])
    b1, b3, b4, b5, b6 = h * _B1, h * _B3, h * _B4, h * _B5_, h * _B6
    e1, e3, e4, e5, e6 = h * _E1, h * _E3, h * _E4, h * _E5, h * _E6
    y5 = [yi + b1 * p1 + b3 * p3 + b4 * p4 + b5 * p5 + b6 * p6
          for yi, p1, p3, p4, p5, p6 in zip(y, k1, k3, k4, k5, k6)]
    err = [e1 * p1 + e3 * p3 + e4 * p4 + e5 * p5 + e6 * p6 for p1, p3, p4, p5, p6 in zip(k1, k3, k4, k5, k6)]
    return y5, err


def integrate_adaptive(f: Rhs, t0: float, y0: Sequence[float], t_out: Sequence[float], rtol: float,
                       atol: float, max_step: float, first_step: float | None = None,
                       on_progress: Callable[[float], None] | None = None) -> tuple[list[list[float]], int]:
    """Integrate from t0 through the increasing output times ``t_out`` (t_out[0] >= t0).

    Steps are chosen by the error control alone; the states at the output times come from
    cubic Hermite interpolation on each step (y and f at both ends, O(h^4), well below the
    tolerance at the steps the control picks), and the last step lands on the last output
    time. f at the end of a step is the next step's first stage, so the dense output costs
    no extra evaluation; the interpolation runs vectorised once at the end.

    Returns the states at ``t_out`` (an array, one row per time) and the number of accepted
    steps. Step control: the RMS of err / (atol + rtol max(|y|, |y_new|)) must be <= 1; h
    grows by at most 5x and shrinks by at most 10x per step (safety 0.9, exponent 1/5).
    """
    import numpy as np

    y = [float(v) for v in y0]
    t = float(t0)
    n = len(y)
    t_end = float(t_out[-1]) if len(t_out) else t
    h = min(first_step or max_step * 0.1, max_step)
    fy = f(t, y)
    knots_t, knots_y, knots_f = [t], [y], [fy]
    steps = 0
    rejected = False
    sqrt = math.sqrt
    while t < t_end:
        last = False
        if t + h >= t_end - 1e-12 * max(1.0, abs(t_end)):
            h_try, last = t_end - t, True
        else:
            h_try = h
        y_new, err = rkf45_step(f, t, y, h_try, fy)
        total = 0.0
        for yi, yn, ei in zip(y, y_new, err):
            ayi, ayn = abs(yi), abs(yn)
            total += (ei / (atol + rtol * (ayi if ayi > ayn else ayn))) ** 2
        norm = sqrt(total / n)
        if not math.isfinite(norm):
            if h_try < 1e-12:
                raise IntegrationError(f"non-finite state at t = {t:.6g} s")
            h = 0.1 * h_try
            continue
        if norm > 1.0:
            rejected = True
            h = h_try * max(0.1, 0.9 * norm ** -0.2)
            if h < 1e-12:
                raise IntegrationError(f"step size underflow at t = {t:.6g} s")
            continue
        t = t_end if last else t + h_try
        y = y_new
        fy = f(t, y)
        knots_t.append(t)
        knots_y.append(y)
        knots_f.append(fy)
        steps += 1
        if on_progress is not None:
            on_progress(t)
        factor = 5.0 if norm == 0.0 else min(5.0, 0.9 * norm ** -0.2)
        if rejected:
            # Right after a rejection the step is not allowed to grow (Hairer, Norsett and
            # Wanner, Solving ODEs I, II.4): it halves the rejections on this problem.
            factor = min(factor, 1.0)
            rejected = False
        if not last or factor < 1.0:
            h = min(max_step, h_try * factor)
    return _hermite(np.asarray(knots_t), np.asarray(knots_y), np.asarray(knots_f, dtype=float),
                    np.asarray(t_out, dtype=float)), steps


def _hermite(kt, ky, kf, t_out):
    """Cubic Hermite interpolation of the step knots at t_out (vectorised)."""
    import numpy as np

    if kt.size == 1:
        return np.repeat(ky[:1], t_out.size, axis=0)
    i = np.clip(np.searchsorted(kt, t_out, side="right") - 1, 0, kt.size - 2)
    h = (kt[i + 1] - kt[i])[:, None]
    s = ((t_out - kt[i])[:, None]) / h
    h00 = (1.0 + 2.0 * s) * (1.0 - s) ** 2
    h10 = s * (1.0 - s) ** 2
    h01 = s * s * (3.0 - 2.0 * s)
    h11 = s * s * (s - 1.0)
    out = h00 * ky[i] + h10 * h * kf[i] + h01 * ky[i + 1] + h11 * h * kf[i + 1]
    # Knots themselves are returned exactly (no rounding from the basis).
    exact = s[:, 0] == 0.0
    out[exact] = ky[i[exact]]
    at_end = t_out == kt[-1]
    out[at_end] = ky[-1]
    return out
