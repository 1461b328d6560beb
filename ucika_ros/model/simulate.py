"""Offline runs: the paper's scenario or any torque schedule, as time series."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .dynamics import FishModel, Readings
from .integrator import IntegrationError, integrate_adaptive, rkf45_step
from .motor import PhaseActuation, TorqueSchedule
from .parameters import ParameterError, Parameters

__all__ = ["SimResult", "simulate"]


@dataclass
class SimResult:
    """Time series of one run, world frame ``odom`` (REP-103), SI units, sampled uniformly."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    fin_angle: np.ndarray      # caudal fin joint angle relative to the body [rad]
    x_rate: np.ndarray
    y_rate: np.ndarray
    yaw_rate: np.ndarray
    fin_rate: np.ndarray
    theta1: np.ndarray
    theta1_rate: np.ndarray
    theta1_accel: np.ndarray
    theta3: np.ndarray
    theta3_rate: np.ndarray
    torque: np.ndarray         # commanded torque [N m] (before clamping to the motor curve)
    frequency: np.ndarray      # tail-beat frequency [Hz] (eq. 22)
    params: Parameters
    steps: int = 0             # accepted integrator steps
    extra: dict = field(default_factory=dict)
    readings: Readings | None = None  # the readings the run used (None: those of params)

    @property
    def power(self):
        """The power budget at every sample (power.PowerSeries; computed once, on first use)."""
        if "power" not in self.extra:
            from .power import power_series

            self.extra["power"] = power_series(self)
        return self.extra["power"]

    @property
    def mechanical_power(self) -> np.ndarray:
        """P_m [W], the power the linkage delivers (power.py)."""
        return self.power.mechanical_power

    @property
    def wake_power(self) -> np.ndarray:
        """P_wake [W], the power the fin gives the water (power.py)."""
        return self.power.wake_power

    @property
    def drag_power(self) -> np.ndarray:
        """P_drag [W], the power of the body drag (power.py)."""
        return self.power.drag_power

    @property
    def thrust(self) -> np.ndarray:
        """Fin force along the body x axis [N] (power.py)."""
        return self.power.thrust

    @property
    def energy_residual(self) -> np.ndarray:
        """P_m - dE/dt - P_wake - P_drag - P_damper [W] (power.py)."""
        return self.power.energy_residual

    def power_summary(self, window: tuple[float, float] | None = None):
        """power.summarize_power over ``window`` (default: the last 10 s)."""
        from .power import summarize_power

        return summarize_power(self, window)

    @property
    def surge(self) -> np.ndarray:
        """Forward speed of M in the body frame [m/s]."""
        return self.x_rate * np.cos(self.yaw) + self.y_rate * np.sin(self.yaw)

    @property
    def sway(self) -> np.ndarray:
        """Leftward speed of M in the body frame [m/s]."""
        return -self.x_rate * np.sin(self.yaw) + self.y_rate * np.cos(self.yaw)

    @property
    def states(self) -> np.ndarray:
        return np.column_stack([self.x, self.y, self.yaw, self.fin_angle,
                                self.x_rate, self.y_rate, self.yaw_rate, self.fin_rate])

    def actuation(self, i: int) -> tuple[float, float, float]:
        return float(self.theta1[i]), float(self.theta1_rate[i]), float(self.theta1_accel[i])


def simulate(params: Parameters, duration: float | None = None,
             torque: float | TorqueSchedule | None = None, output_rate: float = 100.0,
             method: str | None = None, on_progress: Callable[[float], None] | None = None,
             readings: Readings | None = None,
             initial_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> SimResult:
    """Run the model from rest for ``duration`` s (default: scenario.duration).

    initial_pose: (x [m], y [m], yaw [rad]) of M in ``odom`` at t = 0 (at rest, fin in line).

    torque: a constant [N m], a TorqueSchedule, or None for scenario.torque.
    method: 'rkf45' (adaptive, rtol/atol/max_step from params) or 'rkf45_fixed'
    (integrator.fixed_step); default integrator.method. Output every 1/output_rate s.
    """
    duration = params["scenario.duration"] if duration is None else float(duration)
    if not (math.isfinite(duration) and duration > 0.0):
        raise ParameterError(f"duration = {duration!r} s: allowed: a finite number > 0")
    if not (math.isfinite(output_rate) and output_rate > 0.0):
        raise ParameterError(f"output_rate = {output_rate!r} Hz: allowed: a finite number > 0")
    method = params["integrator.method"] if method is None else method
    if method not in ("rkf45", "rkf45_fixed"):
        raise ParameterError(f"method = {method!r}: allowed: 'rkf45', 'rkf45_fixed'")
    if torque is None:
        torque = params["scenario.torque"]
    schedule = torque if isinstance(torque, TorqueSchedule) else TorqueSchedule.constant(float(torque))
    actuation = PhaseActuation.from_parameters(params, schedule)
    model = FishModel(params, readings)

    n_out = int(math.floor(duration * output_rate + 1e-9)) + 1
    t_out = [i / output_rate for i in range(n_out)]
    try:
        x0, y0_, yaw0 = initial_pose
    except (TypeError, ValueError):
        raise ParameterError(f"initial_pose = {initial_pose!r}: allowed: (x, y, yaw)") from None
    y0 = model.initial_state(x0, y0_, yaw0)

    def rhs(t, y):
        return model.derivatives(y, actuation.sample(t))

    if method == "rkf45":
        states, steps = integrate_adaptive(rhs, 0.0, y0, t_out, params["integrator.rtol"],
                                           params["integrator.atol"], params["integrator.max_step"],
                                           on_progress=on_progress)
    else:
        states, steps = _integrate_fixed(rhs, y0, t_out, params["integrator.fixed_step"], on_progress)

    arr = np.asarray(states, dtype=float)
    if arr.shape != (n_out, 8):
        raise IntegrationError(f"integrator returned {arr.shape} states for {n_out} output times")
    if not np.all(np.isfinite(arr)):
        raise IntegrationError("the state became non-finite; the parameter set is not physical")
    t_arr = np.asarray(t_out)
    theta1, theta1_rate, theta1_accel = actuation.sample_array(t_arr)
    theta3, theta3_rate, _ = model.tail_angles_array(theta1, theta1_rate, theta1_accel)
    segment = np.clip(np.searchsorted(schedule.times, t_arr, side="right") - 1, 0, None)
    return SimResult(
        t=t_arr, x=arr[:, 0], y=arr[:, 1], yaw=arr[:, 2], fin_angle=arr[:, 3],
        x_rate=arr[:, 4], y_rate=arr[:, 5], yaw_rate=arr[:, 6], fin_rate=arr[:, 7],
        theta1=theta1, theta1_rate=theta1_rate, theta1_accel=theta1_accel,
        theta3=theta3, theta3_rate=theta3_rate,
        torque=np.asarray(schedule.torques)[segment],
        frequency=actuation.frequency_array(t_arr),
        params=params, steps=steps, readings=readings)


def _integrate_fixed(rhs, y0, t_out, dt, on_progress):
    """Fixed steps of dt on the grid t_k = k dt (times from integers: no drift)."""
    y = list(y0)
    out = [list(y)]
    k = 0
    for target in t_out[1:]:
        while (k + 1) * dt <= target + 1e-9 * dt:
            y, _ = rkf45_step(rhs, k * dt, y, dt)
            k += 1
        if abs(k * dt - target) > 1e-9 * dt:
            # Land on the output time with a partial step.
            y_out, _ = rkf45_step(rhs, k * dt, y, target - k * dt)
            out.append(y_out)
        else:
            out.append(list(y))
        if on_progress is not None:
            on_progress(target)
    return out, k
