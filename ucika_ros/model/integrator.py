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


def rkf45_step(f: Rhs, t: float, y: list[float], h: float,
               k1: Sequence[float] | None = None) -> tuple[list[float], list[float]]:
    """One RKF45 step: (5th-order solution, error estimate y5 - y4). ``k1`` = f(t, y) if known."""
    if k1 is None:
        k1 = f(t, y)
    a = _A[1]
    k2 = f(t + _C[1] * h, [yi + h * a[0] * p1 for yi, p1 in zip(y, k1)])
    a = _A[2]
    k3 = f(t + _C[2] * h, [yi + h * (a[0] * p1 + a[1] * p2) for yi, p1, p2 in zip(y, k1, k2)])
    a = _A[3]
    k4 = f(t + _C[3] * h, [yi + h * (a[0] * p1 + a[1] * p2 + a[2] * p3)
                           for yi, p1, p2, p3 in zip(y, k1, k2, k3)])
    a = _A[4]
    k5 = f(t + _C[4] * h, [yi + h * (a[0] * p1 + a[1] * p2 + a[2] * p3 + a[3] * p4)
                           for yi, p1, p2, p3, p4 in zip(y, k1, k2, k3, k4)])
    a = _A[5]
    k6 = f(t + _C[5] * h, [yi + h * (a[0] * p1 + a[1] * p2 + a[2] * p3 + a[3] * p4 + a[4] * p5)
                           for yi, p1, p2, p3, p4, p5 in zip(y, k1, k2, k3, k4, k5)])
    b0, _, b2, b3, b4, b5 = _B5
    e0, _, e2, e3, e4, e5 = _E
    y5 = [yi + h * (b0 * p1 + b2 * p3 + b3 * p4 + b4 * p5 + b5 * p6)
          for yi, p1, p3, p4, p5, p6 in zip(y, k1, k3, k4, k5, k6)]
    err = [h * (e0 * p1 + e2 * p3 + e3 * p4 + e4 * p5 + e5 * p6) for p1, p3, p4, p5, p6 in zip(k1, k3, k4, k5, k6)]
    return y5, err


def integrate_adaptive(f: Rhs, t0: float, y0: Sequence[float], t_out: Sequence[float], rtol: float,
                       atol: float, max_step: float, first_step: float | None = None,
                       on_progress: Callable[[float], None] | None = None) -> tuple[list[list[float]], int]:
    """Integrate from t0 through the increasing output times ``t_out``.

    Steps are chosen by the error control alone; the states at the output times come from
    cubic Hermite interpolation on each step (y and f at both ends, O(h^4), well below the
    tolerance at the steps the control picks), and the last step lands on the last output
    time. f at the end of a step is the next step's first stage, so the dense output costs
    no extra evaluation.

    Returns the states at ``t_out`` and the number of accepted steps. Step control: the
    RMS of err / (atol + rtol max(|y|, |y_new|)) must be <= 1; h grows by at most 5x and
    shrinks by at most 10x per step (safety factor 0.9, exponent 1/5).
    """
    y = [float(v) for v in y0]
    t = float(t0)
    n = len(y)
    t_end = float(t_out[-1]) if len(t_out) else t
    h = min(first_step or max_step * 0.1, max_step)
    out: list[list[float]] = []
    n_out = len(t_out)
    j = 0
    steps = 0
    fy = list(f(t, y))
    while j < n_out and t_out[j] <= t:
        out.append(list(y))
        j += 1
    while j < n_out:
        last = False
        if t + h >= t_end - 1e-12 * max(1.0, abs(t_end)):
            h_try, last = t_end - t, True
        else:
            h_try = h
        y_new, err = rkf45_step(f, t, y, h_try, fy)
        total = 0.0
        for yi, yn, ei in zip(y, y_new, err):
            scale = atol + rtol * max(abs(yi), abs(yn))
            total += (ei / scale) ** 2
        norm = math.sqrt(total / n)
        if not math.isfinite(norm):
            if h_try < 1e-12:
                raise IntegrationError(f"non-finite state at t = {t:.6g} s")
            h = 0.1 * h_try
            continue
        if norm > 1.0:
            h = h_try * max(0.1, 0.9 * norm ** -0.2)
            if h < 1e-12:
                raise IntegrationError(f"step size underflow at t = {t:.6g} s")
            continue
        t_new = t_end if last else t + h_try
        f_new = list(f(t_new, y_new))
        # Outputs inside (t, t_new]: cubic Hermite.
        while j < n_out and t_out[j] <= t_new:
            tj = t_out[j]
            if tj == t_new:
                out.append(list(y_new))
            else:
                s_ = (tj - t) / h_try
                h00 = (1.0 + 2.0 * s_) * (1.0 - s_) ** 2
                h10 = s_ * (1.0 - s_) ** 2
                h01 = s_ * s_ * (3.0 - 2.0 * s_)
                h11 = s_ * s_ * (s_ - 1.0)
                out.append([h00 * a + h10 * h_try * da + h01 * b + h11 * h_try * db
                            for a, da, b, db in zip(y, fy, y_new, f_new)])
            j += 1
            if on_progress is not None:
                on_progress(tj)
        t, y, fy = t_new, y_new, f_new
        steps += 1
        factor = 5.0 if norm == 0.0 else min(5.0, 0.9 * norm ** -0.2)
        h = min(max_step, h_try * factor) if not last or factor < 1.0 else h
    return out, steps
