"""The UC-Ika 1 design problem on the model: one evaluation (a run from rest to the limit
cycle, its objectives and constraint margins) and :func:`model_problem`."""

from __future__ import annotations

import math
import time
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from ..errors import AnalysisError
from .problem import (
    CONSTRAINTS,
    OBJECTIVES,
    PARAMETER_CONSTRAINTS,
    DesignVariable,
    EvalSettings,
    Problem,
    baseline_value,
    design_parameters,
    finite,
    parameter_values,
    parse_objectives,
    parse_variable,
)


def power_metrics(params, result, metrics) -> dict[str, Any]:
    """The power budget over the cruising window (``SimResult.power_summary``, docs/model.md) and
    what follows from it: P_m, the mechanical power the linkage delivers; froude_efficiency
    T U / P_m and cost_of_transport P_m / (m g U), the model's own definitions (U: the window's
    mean speed); speed_per_watt, the cruise speed over P_m; and the mean load torque on the
    motor, P_m / (2 pi f) (a shaft turning once per beat, eq. 22's reading), which eq. 22's
    torque at f must cover.
    """
    window = (metrics.cruise_window_start, metrics.cruise_window_end)
    power = result.power_summary(window)
    p_m = power.mechanical_power
    sel = (result.t >= window[0] - 1e-9) & (result.t <= window[1] + 1e-9)
    freq = float(np.median(result.frequency))
    return {
        "mean_thrust": power.thrust,
        "mechanical_power": p_m,
        "wake_power": power.wake_power,
        "energy_residual": power.energy_residual,
        "froude_efficiency": power.froude_efficiency,
        "cost_of_transport": power.cost_of_transport,
        "speed_per_watt": metrics.cruise_speed / p_m if p_m > 0 else None,
        "load_torque": p_m / (2.0 * math.pi * freq) if freq > 0 else None,
        "_alpha": np.degrees(np.abs(np.asarray(result.power.angle_of_attack)[sel])),
    }


ROW_KEYS = (
    "cruise_speed",
    "froude_efficiency",
    "cost_of_transport",
    "speed_per_watt",
    "mechanical_power",
    "wake_power",
    "energy_residual",
    "mean_thrust",
    "torque",
    "load_torque",
    "tail_beat_frequency",
    "strouhal",
    "strouhal_te",
    "trailing_edge_amplitude",
    "reduced_frequency",
    "reduced_frequency_bound",
    "min_joint_damping",
    "yaw_amplitude",
    "fin_amplitude",
    "transient_time",
    "cruise_drift",
    "theta1_max",
    "stall_fraction_below",
    "stall_angle",
    "max_angle_of_attack",
    "max_fin_joint",
    "max_theta3",
    "duration",
    "unsteadiness",
    "error",
)


def _unsteadiness(result, traj, metrics, frequency: float, periods: float) -> float:
    """How far a run is from its limit cycle: the relative change of the cruise speed and of the
    Froude efficiency between the cruising window at the end of the run and the same window
    ending at half its duration (for a transient that decays, the change over the second half
    of a run bounds what is left of it)."""
    from ..metrics import compute_metrics

    half = float(result.t[(result.t.size - 1) // 2])
    window = (half - periods / frequency, half)
    early = compute_metrics(traj, window=window, frequency=frequency)
    change = abs(early.cruise_speed - metrics.cruise_speed) / max(metrics.cruise_speed, 1e-12)
    late_eta = result.power_summary(
        (metrics.cruise_window_start, metrics.cruise_window_end)
    ).froude_efficiency
    early_eta = result.power_summary(window).froude_efficiency
    if late_eta is not None and early_eta is not None and late_eta > 0:
        change = max(change, abs(early_eta - late_eta) / late_eta)
    return float(change)


def trailing_edge(x, y, yaw, theta1, theta3, fin_angle, params) -> tuple[np.ndarray, np.ndarray]:
    """World position [m] of the fin's trailing edge, frame ``odom``: the point a chord
    c = 2 fin.half_chord behind the fin joint F along the fin (the leading edge at F, so
    that G lies fg behind it, docs/model.md), i.e. eqs. 9-10 with FG replaced by c:
    TE = M - [MO e(yaw) + OC e(yaw + theta1) + CF e(yaw + theta3) + c e(yaw + fin_angle)]."""
    from ..trajectory import tail_tip_from_angles

    geometry = {k: float(params[k]) for k in ("linkage.mo", "linkage.oc", "linkage.cf")}
    geometry["linkage.fg"] = 2.0 * float(params["fin.half_chord"])
    return tail_tip_from_angles(x, y, yaw, theta1, theta3, fin_angle, geometry)


def fin_validity(run, params, window: tuple[float, float], frequency: float) -> dict[str, float | None]:
    """Where the fin model is valid (``run``: a SimResult or anything with t, x, y, yaw,
    fin_angle, theta1 and theta3):

    trailing_edge_amplitude
        A_TE [m], the peak-to-peak excursion of the trailing edge (:func:`trailing_edge`)
        perpendicular to the mean course, per tail-beat period, averaged over the periods of
        ``window`` (the cruising window; ``analysis.metrics``' tail-tip definition applied to
        the trailing edge instead of G).
    strouhal_te
        St_TE = f A_TE / U: f the tail-beat ``frequency`` [Hz], U the cruise speed over the
        window (the slope of the position fit, ``analysis.metrics``).
    reduced_frequency
        k = pi f c / U = omega c / (2 U), c = 2 fin.half_chord the chord.
    """
    from ..metrics import compute_metrics
    from ..trajectory import Trajectory

    te_x, te_y = trailing_edge(run.x, run.y, run.yaw, run.theta1, run.theta3, run.fin_angle, params)
    traj = Trajectory(
        t=run.t, x=run.x, y=run.y, yaw=run.yaw, fin_angle=run.fin_angle, tail_x=te_x, tail_y=te_y
    )
    m = compute_metrics(traj, window=window, frequency=frequency)
    chord = 2.0 * float(params["fin.half_chord"])
    speed = m.cruise_speed
    return {
        "trailing_edge_amplitude": m.tail_amplitude,
        "strouhal_te": m.strouhal,
        "reduced_frequency": math.pi * frequency * chord / speed if speed > 0 else None,
    }


def _band_margin(value: float | None, low: float, high: float) -> float:
    """>= 0 inside [low, high]: the smaller relative distance to either end (NaN if undefined)."""
    if value is None or not math.isfinite(value):
        return math.nan
    below = value / low - 1.0 if low > 0 else math.inf
    return min(below, 1.0 - value / high)


def evaluate_design(
    values: Mapping[str, float], base_flat: Mapping[str, Any], settings: EvalSettings
) -> dict[str, Any]:
    """Simulate one design and return its objectives, constraint margins and diagnostics.

    Plain data in and out (a process pool or a Dask worker runs it). Nothing is raised: a design
    that cannot be simulated gets a negative ``margin_model`` and an ``error`` message.
    """
    from ucika_ros.model import simulate
    from ucika_ros.model.linkage import TailLinkage
    from ucika_ros.model.motor import MotorCurve

    from ..metrics import compute_metrics
    from ..steady import NotSettledError, is_settled, unsettled_message
    from ..trajectory import from_sim_result

    started = time.perf_counter()
    row: dict[str, Any] = {k: None for k in ROW_KEYS}
    margins = {name: 0.0 for name in CONSTRAINTS}
    lim = settings.limits
    try:
        params = design_parameters(base_flat, values)
        curve = MotorCurve.from_parameters(params)
        torque = float(params["scenario.torque"])
        row["torque"] = torque
        margins["motor_torque"] = min(torque, curve.stall_torque - torque) / curve.stall_torque
        linkage = TailLinkage.from_parameters(params)
        row["theta1_max"] = linkage.max_theta1
        margins["linkage"] = 1.0 - params["motor.amplitude"] / linkage.max_theta1
        if margins["linkage"] < 0 or margins["motor_torque"] <= 0:
            raise AnalysisError(
                "not simulated: the linkage does not close over the stroke"
                if margins["linkage"] < 0
                else "not simulated: the torque leaves eq. 22's range"
            )
        freq = curve.frequency(torque)
        # At least two cruising windows, so that the window starts after some of the transient.
        duration = min(max(settings.duration, 2.0 * settings.periods / freq), settings.max_duration)
        # A whole number of samples per tail-beat period: window means over whole periods are then
        # exact for every harmonic the sampling resolves (P_m swings far wider than its mean).
        rate = freq * math.ceil(settings.output_rate / freq)
        while True:
            result = simulate(params, duration=duration, torque=torque, output_rate=rate)
            traj = from_sim_result(result)
            m = compute_metrics(traj, periods=settings.periods, frequency=freq)
            drift = _unsteadiness(result, traj, m, freq, settings.periods)
            # The settling rule of analysis.steady (speed steady across the window), and the
            # efficiency steady over the run's second half.
            settled = is_settled(m.cruise_drift) and drift <= settings.drift_tolerance
            if settled or duration >= settings.max_duration:
                break
            duration = min(2.0 * duration, settings.max_duration)
        row["duration"] = duration
        row["unsteadiness"] = drift
        for key in (
            "cruise_speed",
            "tail_beat_frequency",
            "strouhal",
            "yaw_amplitude",
            "fin_amplitude",
            "transient_time",
            "cruise_drift",
        ):
            row[key] = getattr(m, key)
        row.update(power_metrics(params, result, m))
        alpha = row.pop("_alpha")
        sel = (result.t >= m.cruise_window_start - 1e-9) & (result.t <= m.cruise_window_end + 1e-9)
        stall = (
            lim.stall_angle
            if lim.stall_angle is not None
            else math.degrees(params.values.get("fin.stall_angle", math.radians(15.0)))
        )
        below = float(np.mean(alpha < stall))
        row.update(
            stall_angle=stall,
            stall_fraction_below=below,
            max_angle_of_attack=float(alpha.max()),
            max_fin_joint=float(np.degrees(np.abs(result.fin_angle[sel] - result.theta3[sel]).max())),
            max_theta3=float(np.degrees(np.abs(result.theta3[sel]).max())),
        )
        margins["stall"] = below - lim.stall_fraction
        f = m.tail_beat_frequency
        row.update(fin_validity(result, params, (m.cruise_window_start, m.cruise_window_end), f))
        margins["strouhal"] = _band_margin(row["strouhal_te"], lim.strouhal_min, lim.strouhal_max)
        k_max, _ = lim.reduced_frequency_bound(params)
        row["reduced_frequency_bound"] = k_max
        k = row["reduced_frequency"]
        margins["reduced_frequency"] = math.nan if k is None else 1.0 - k / k_max
        # A rubber joint with loss factor eta dissipates like a viscous damper c = eta K / omega.
        damping, stiffness = float(params["fin.damping"]), float(params["fin.spring_stiffness"])
        row["min_joint_damping"] = lim.min_joint_loss_factor * stiffness / (2.0 * math.pi * freq)
        margins["joint_damping"] = (
            damping / row["min_joint_damping"] - 1.0 if row["min_joint_damping"] > 0 else 1.0
        )
        margins["joint_spring"] = (
            stiffness / lim.min_joint_stiffness - 1.0 if lim.min_joint_stiffness > 0 else 1.0
        )
        margins["fin_joint"] = 1.0 - row["max_fin_joint"] / lim.max_fin_joint
        margins["theta3"] = 1.0 - row["max_theta3"] / lim.max_theta3
        if row["load_torque"] is not None:
            # The motor must carry the tail's mean load at the speed eq. 22 gives it.
            margins["motor_torque"] = min(
                margins["motor_torque"], 1.0 - max(row["load_torque"], 0.0) / torque
            )
        if not is_settled(m.cruise_drift):
            raise NotSettledError(
                unsettled_message(
                    "the run", duration, m.cruise_drift, settings.periods, True, "--max-duration"
                )
            )
        if drift > settings.drift_tolerance:
            raise NotSettledError(
                f"the run is not at the limit cycle after {duration:g} s (speed or efficiency changes by "
                f"{100 * drift:.2f} % over its second half); give a longer --max-duration "
                f"(e.g. --max-duration {2 * duration:g}) or a larger --drift-tolerance"
            )
        undefined = [o.name for o in OBJECTIVES.values() if not finite(row[o.column])]
        if undefined:
            raise AnalysisError(f"undefined objective(s): {', '.join(undefined)} (no net thrust or power)")
        undefined = [k for k, v in margins.items() if k != "model" and not math.isfinite(v)]
        if undefined:
            raise AnalysisError(f"undefined constraint margin(s): {', '.join(undefined)}")
        margins["model"] = 1.0
    except Exception as err:  # one bad design must not end the search
        row["error"] = f"{type(err).__name__}: {err}"
        margins["model"] = -1.0
    row.update({f"margin_{k}": float(v) for k, v in margins.items()})
    row["wall_time"] = time.perf_counter() - started
    return row


def model_problem(
    variables: Sequence[str | DesignVariable],
    objectives: str | Sequence[str] = "efficiency",
    base=None,
    settings: EvalSettings | None = None,
    constraints: Iterable[str] | None = None,
    description: Mapping[str, Any] | None = None,
    without: Iterable[str] = (),
    uncertain: Iterable[str] | None = None,
) -> Problem:
    """The UC-Ika 1 design problem on the model (``evaluate_design``).

    ``constraints``: the constraints applied (default: every one of ``CONSTRAINTS``, those of
    ``PARAMETER_CONSTRAINTS`` only when the design varies their parameter), less ``without``.
    ``uncertain``: parameters of the robustness table (default: :func:`uncertain_coefficients`
    of the base set); each is moved by +-50 % at the optimum."""
    from ucika_ros.model.parameters import PARAMETER_SPECS, load_parameters

    base = base if base is not None else load_parameters()
    settings = (settings or EvalSettings()).validate()
    variables = [parse_variable(v, base) if isinstance(v, str) else v for v in variables]
    without = tuple(without)
    unknown = [c for c in without if c not in CONSTRAINTS or c == "model"]
    if unknown:
        raise AnalysisError(
            f"--without {unknown[0]}: not a constraint one can leave out; known: "
            + ", ".join(c for c in CONSTRAINTS if c != "model")
        )
    names = {v.name for v in variables}
    notes = []
    if constraints is None:
        chosen = []
        for c in CONSTRAINTS:
            if c in without:
                continue
            if c in PARAMETER_CONSTRAINTS and PARAMETER_CONSTRAINTS[c] not in names:
                notes.append(
                    f"constraint {c} not applied: {PARAMETER_CONSTRAINTS[c]} is not a design variable "
                    "(its margin is reported all the same)"
                )
                continue
            chosen.append(c)
        chosen = tuple(chosen)
    else:
        chosen = tuple(c for c in constraints if c not in without)
    unknown = [c for c in chosen if c not in CONSTRAINTS]
    if unknown:
        raise AnalysisError(f"unknown constraint '{unknown[0]}'; known: {', '.join(CONSTRAINTS)}")
    if "model" not in chosen:
        chosen = chosen + ("model",)  # a design that cannot be simulated is never feasible
    baseline = {v.name: baseline_value(base, v.name) for v in variables}
    if uncertain is None:
        uncertain = uncertain_coefficients(base)
    else:
        specs = {spec.name: spec for spec in PARAMETER_SPECS}
        bad = [n for n in uncertain if n not in specs or specs[n].kind is not float]
        if bad:
            raise AnalysisError(f"--uncertain {bad[0]}: not a numeric model parameter")
        uncertain = tuple((n, specs[n].description) for n in dict.fromkeys(uncertain))
    return Problem(
        variables=list(variables),
        objectives=parse_objectives(objectives),
        evaluate=evaluate_design,
        context=(base.to_flat(), settings),
        constraints=chosen,
        baseline=baseline,
        base=base,
        numeric_columns=tuple(k for k in ROW_KEYS if k != "error") + ("wall_time",),
        description={
            "settings": settings.to_dict(),
            "reduced_frequency_bound": dict(
                zip(("value", "source"), settings.limits.reduced_frequency_bound(base))
            ),
            **(description or {}),
        },
        uncertain=uncertain,
        notes=notes,
    )


#: The uncertain coefficients of the robustness table: (what, parameter); each is moved by
#: +-50 % at the optimum. Every name is a parameter of the model (a test checks it): a name the
#: parameter set does not have is an error, never a blank row.
UNCERTAIN_COEFFICIENTS = (
    ("fin profile drag C_D0", "fin.profile_drag"),
    ("joint damping", "fin.damping"),
    ("lift slope", "fin.lift_slope_factor"),
    ("fin added mass", "fin.added_mass_factor"),
    ("separated normal force C_N90", "fin.normal_force_coefficient"),
    ("body drag C_Dx", "drag.cx"),
    ("fin inertia I_c", "fin.inertia"),
)


def uncertain_coefficients(base) -> tuple[tuple[str, str], ...]:
    """(what, parameter) of every entry of ``UNCERTAIN_COEFFICIENTS`` for ``base``. With the
    plate model's inertia from geometry (physics.fin_inertia_from_geometry) I_c follows
    fin.mass, so that is the parameter moved. AnalysisError if ``base`` lacks one."""
    values = parameter_values(base)
    out = []
    for label, name in UNCERTAIN_COEFFICIENTS:
        if (
            name == "fin.inertia"
            and values.get("physics.fin_plate_model")
            and values.get("physics.fin_inertia_from_geometry")
        ):
            name = "fin.mass"
        if name not in values:
            raise AnalysisError(
                f"robustness table: '{label}' needs the parameter '{name}', which this parameter set "
                "does not have; give the list with --uncertain PARAM or --no-robustness"
            )
        out.append((label, name))
    return tuple(out)
