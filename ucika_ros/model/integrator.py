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


def rkf45_step(f: Rhs, t: float, y: list[float], h: float) -> tuple[list[float], list[float]]:
    """One RKF45 step: (5th-order solution, error estimate y5 - y4)."""
    n = len(y)
    k1 = f(t, y)
    k2 = f(t + _C[1] * h, [y[i] + h * (_A[1][0] * k1[i]) for i in range(n)])
    a = _A[2]
    k3 = f(t + _C[2] * h, [y[i] + h * (a[0] * k1[i] + a[1] * k2[i]) for i in range(n)])
    a = _A[3]
    k4 = f(t + _C[3] * h, [y[i] + h * (a[0] * k1[i] + a[1] * k2[i] + a[2] * k3[i]) for i in range(n)])
    a = _A[4]
    k5 = f(t + _C[4] * h,
           [y[i] + h * (a[0] * k1[i] + a[1] * k2[i] + a[2] * k3[i] + a[3] * k4[i]) for i in range(n)])
    a = _A[5]
    k6 = f(t + _C[5] * h,
           [y[i] + h * (a[0] * k1[i] + a[1] * k2[i] + a[2] * k3[i] + a[3] * k4[i] + a[4] * k5[i])
            for i in range(n)])
    b, e = _B5, _E
    y5 = [y[i] + h * (b[0] * k1[i] + b[2] * k3[i] + b[3] * k4[i] + b[4] * k5[i] + b[5] * k6[i])
          for i in range(n)]
    err = [h * (e[0] * k1[i] + e[2] * k3[i] + e[3] * k4[i] + e[4] * k5[i] + e[5] * k6[i]) for i in range(n)]
    return y5, err


def integrate_adaptive(f: Rhs, t0: float, y0: Sequence[float], t_out: Sequence[float], rtol: float,
                       atol: float, max_step: float, first_step: float | None = None,
                       on_progress: Callable[[float], None] | None = None) -> tuple[list[list[float]], int]:
    """Integrate from t0 through the increasing output times ``t_out``; steps land on each.

    Returns the states at ``t_out`` and the number of accepted steps. Step control: the
    RMS of err / (atol + rtol max(|y|, |y_new|)) must be <= 1; h grows by at most 5x and
    shrinks by at most 10x per step (safety factor 0.9, exponent 1/5).
    """
    y = [float(v) for v in y0]
    t = float(t0)
    n = len(y)
    h = min(first_step or max_step * 0.1, max_step)
    out: list[list[float]] = []
    steps = 0
    for target in t_out:
        while t < target:
            last = False
            if t + h >= target - 1e-12 * max(1.0, abs(target)):
                h_try, last = target - t, True
            else:
                h_try = h
            y_new, err = rkf45_step(f, t, y, h_try)
            total = 0.0
            for i in range(n):
                scale = atol + rtol * max(abs(y[i]), abs(y_new[i]))
                total += (err[i] / scale) ** 2
            norm = math.sqrt(total / n)
            if not math.isfinite(norm):
                if h_try < 1e-12:
                    raise IntegrationError(f"non-finite state at t = {t:.6g} s")
                h = 0.1 * h_try
                continue
            if norm <= 1.0:
                t = target if last else t + h_try
                y = y_new
                steps += 1
                factor = 5.0 if norm == 0.0 else min(5.0, 0.9 * norm ** -0.2)
                if not last or factor < 1.0:
                    h = min(max_step, h_try * factor)
            else:
                h = h_try * max(0.1, 0.9 * norm ** -0.2)
                if h < 1e-12:
                    raise IntegrationError(f"step size underflow at t = {t:.6g} s")
        out.append(list(y))
        if on_progress is not None:
            on_progress(t)
    return out, steps
