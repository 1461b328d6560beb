"""The model's hot path: eqs. 2-26 on the actuation, with the RKF45 drivers bound to it.

``fish_rhs`` is the right-hand side the integrator drivers call (integrator.py): the
actuation theta1(t) (eq. 11 on the phase segments of motor.py, or one sample per RKF45
stage), theta3 from the tail polynomial (polynomial.py) and the accelerations of
dynamics.fish_accelerations (eqs. 9-26). ``fish`` holds the drivers specialised to it,
compiled with numba when available (jit.py), plain Python otherwise; both run this
source. The system data ``m`` is a tuple of plain values and float arrays:

    m = (coefficients, tail, limit, amplitude, starts, phases, omegas, samples)

coefficients: FishModel.coefficients (dynamics.COEFFICIENT_NAMES); tail, limit: the tail
polynomial (OddPolynomialLinkage.coefficients, .limit); amplitude, starts, phases, omegas:
the phase segments (motor.PhaseActuation); samples: (theta1, rate, accel) per RKF45 stage
for one step, or no rows when the phase segments drive the tail.
"""

from __future__ import annotations

import numpy as np

from .dynamics import fish_accelerations
from .integrator import DRIVERS
from .jit import ENABLED, jit, specialize, uncompiled
from .motor import phase_sample
from .polynomial import tail_angles

__all__ = ["fish_rhs", "fish", "python", "batch_select", "NO_SAMPLES"]

#: ``samples`` of a system driven by its phase segments.
NO_SAMPLES = np.zeros((0, 3))


@jit
def fish_rhs(m, t, stage, y, out):
    """d(state)/dt at (t, y) into out (state order: dynamics.STATE_NAMES)."""
    k, tail, limit, amplitude, starts, phases, omegas, samples = m
    if len(samples) > 0:
        theta1, w1, a1 = samples[stage][0], samples[stage][1], samples[stage][2]
    else:
        theta1, w1, a1 = phase_sample(amplitude, starts, phases, omegas, t, False)
    theta3, w3, a3 = tail_angles(tail, limit, theta1, w1, a1)
    acc = fish_accelerations(k, y[2], y[3], y[4], y[5], y[6], y[7], theta1, w1, a1, theta3, w3, a3)
    out[0] = y[4]
    out[1] = y[5]
    out[2] = y[6]
    out[3] = y[7]
    out[4] = acc[0]
    out[5] = acc[1]
    out[6] = acc[2]
    out[7] = acc[3]


@jit
def batch_select(batch, r):
    """System r of a batch: (coefficients, tail, limits, amplitudes, starts, phases, omegas),
    one row (or value) per run, and the (empty) samples all share. (An argument, not the
    global NO_SAMPLES: numba types a global array as read-only, a second specialisation.)"""
    k, tail, limits, amplitudes, starts, phases, omegas, samples = batch
    return (k[r], tail[r], limits[r], amplitudes[r], starts[r], phases[r], omegas[r], samples)


#: The RKF45 drivers on the fish model: compiled when numba is enabled.
fish = specialize(DRIVERS, "fish", compiled=ENABLED, parallel=("_batch",), rhs=fish_rhs, select=batch_select)
#: The same drivers uncompiled (the reference for the compiled ones; UCIKA_JIT=0 uses them).
python = specialize(DRIVERS, "fish_python", compiled=False, rhs=uncompiled(fish_rhs),
                    select=uncompiled(batch_select))


def warm_up() -> float:
    """Compile (or load from the disk cache) every compiled entry point the package uses, on
    a tiny run: a process that starts nodes or runs many short jobs pays it once, up front.
    Returns the wall seconds it took."""
    import time

    from .dynamics import FishModel
    from .parameters import Parameters
    from .power import power_series
    from .simulate import simulate, simulate_batch

    start = time.perf_counter()
    params = Parameters.defaults()
    result = simulate(params, duration=0.05)
    simulate(params, duration=0.05, method="rkf45_fixed")
    simulate_batch([params], duration=0.05)
    simulate_batch([params], duration=0.05, method="rkf45_fixed")
    power_series(result)
    model = FishModel(params)
    model.step(model.initial_state(), 0.0, 0.005, lambda t: (0.0, 0.0, 0.0))
    return time.perf_counter() - start
