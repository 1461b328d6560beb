"""Synthetic swimming records with known metrics, for tests and for trying the tools."""

from __future__ import annotations

import math

import numpy as np

from .trajectory import Trajectory

__all__ = ["synthetic_trajectory", "expected_transient_time"]


def synthetic_trajectory(duration: float = 60.0, rate: float = 100.0, speed: float = 0.29,
                         frequency: float = 1.0, tau: float = 5.0, lateral: float = 0.02,
                         yaw: float = 0.1, fin: float | None = 0.3, tail: float | None = 0.1,
                         heading: float = 0.0, noise: float = 0.0, seed: int = 0,
                         t0: float = 0.0) -> Trajectory:
    """A robot that accelerates as U (1 - exp(-t/tau)) along ``heading`` while oscillating.

    Lateral displacement ``lateral`` sin(w t), yaw ``yaw`` sin(w t + 0.3) about the course,
    fin angle ``fin`` sin(w t + 1), tail tip 0.4 m behind on the course with a lateral
    excursion (from the course) of ``tail`` peak to peak. ``noise``: standard deviation of white noise added to x, y (m),
    and noise / 0.1 m to the angles (rad).
    """
    rng = np.random.default_rng(seed)
    t = t0 + np.arange(int(round(duration * rate)) + 1) / rate
    tt = t - t0
    w = 2.0 * math.pi * frequency
    s = speed * (tt - tau * (1.0 - np.exp(-tt / tau))) if tau > 0 else speed * tt
    p = lateral * np.sin(w * tt)
    c, sn = math.cos(heading), math.sin(heading)
    x = c * s - sn * p
    y = sn * s + c * p
    psi = heading + yaw * np.sin(w * tt + 0.3)
    kwargs = {}
    if fin is not None:
        kwargs["fin_angle"] = fin * np.sin(w * tt + 1.0)
    if tail is not None:
        ts, tp = s - 0.4, 0.5 * tail * np.sin(w * tt + 0.7)
        kwargs["tail_x"] = c * ts - sn * tp
        kwargs["tail_y"] = sn * ts + c * tp
    if noise > 0:
        x = x + rng.normal(0, noise, x.size)
        y = y + rng.normal(0, noise, y.size)
        psi = psi + rng.normal(0, noise / 0.1, psi.size)
        if "fin_angle" in kwargs:
            kwargs["fin_angle"] = kwargs["fin_angle"] + rng.normal(0, noise / 0.1, psi.size)
    return Trajectory(t=t, x=x, y=y, yaw=psi, source="synthetic", **kwargs)


def expected_transient_time(tau: float, frequency: float, fraction: float = 0.95) -> float:
    """When the one-period centred average of U (1 - exp(-t/tau)) reaches ``fraction`` U."""
    h = 1.0 / (2.0 * frequency * tau)
    k = math.sinh(h) / h
    return tau * math.log(k / (1.0 - fraction))
