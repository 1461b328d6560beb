"""The readings of the paper's ambiguous points, run side by side (docs/model.md).

    python -m ucika_ros.analysis.readings [--markdown]

Each row is the paper's scenario under one reading; the columns are the dynamic
quantities the paper reports and their error against it. Regenerates the table in
docs/model.md, "Readings tried".
"""

from __future__ import annotations

import argparse
import sys

from ..model import IntegrationError, MotorCurve, Parameters, simulate
from ..model.dynamics import Readings
from .reproduce import PAPER, reproduce

DYNAMIC = ("cruise_speed", "transient_time", "lateral_amplitude", "yaw_amplitude", "fin_amplitude")

# (label, parameter changes, Readings override or None)
VARIANTS = (
    ("as printed (default): world-frame drag, eq. 26 lever from M, F_L + F_I", {}, None),
    ("eq. 26 lever arm from the fin joint F", {"interpretation.fin_moment_arm": "fin_joint"}, None),
    ("body-frame drag (eqs. 14-15)", {"interpretation.drag_frame": "body"}, None),
    ("body-frame drag and lever from F (rigid-body physics)",
     {"interpretation.drag_frame": "body", "interpretation.fin_moment_arm": "fin_joint"}, None),
    ("fin inertia relative to the body (eq. 26)", {"interpretation.fin_inertia": "relative"}, None),
    ("linear linkage theta3 = lambda theta1 (eq. 12)", {"linkage.solution": "linear"}, None),
    ("Table 2's f = 1.5 read as 1.5 Hz", {"scenario.torque": "1.5Hz"}, None),
    ("F_L - F_I as printed in eqs. 20-21", {}, Readings(inertia_sign=-1.0)),
)


def run_variants(base: Parameters | None = None):
    base = base or Parameters.defaults()
    rows = []
    for label, changes, readings in VARIANTS:
        changes = dict(changes)
        if changes.get("scenario.torque") == "1.5Hz":
            changes["scenario.torque"] = MotorCurve.from_parameters(base).torque_for_frequency(1.5)
        params = base.replace(changes)
        if readings is not None:
            readings = Readings(inertia_sign=readings.inertia_sign,
                                absolute_fin_inertia=True, body_frame_drag=False, fin_moment_about_joint=False)
        try:
            result = simulate(params, readings=readings)
        except IntegrationError as err:
            rows.append((label, None, str(err)))
            continue
        table = {q.name: q for q in reproduce(params, result)}
        rows.append((label, table, ""))
    return rows


def markdown(rows) -> str:
    head = "| reading | " + " | ".join(f"{n} ({PAPER[n][1]}) paper {PAPER[n][0]:g}" for n in DYNAMIC) + " |"
    lines = [head, "|" + "---|" * (len(DYNAMIC) + 1)]
    for label, table, error in rows:
        if table is None:
            lines.append(f"| {label} | " + " | ".join(["fails"] * (len(DYNAMIC) - 1)) + f" | {error} |")
            continue
        cells = []
        for name in DYNAMIC:
            q = table[name]
            cells.append("n/a" if q.model is None else f"{q.model:.4g} ({q.error_percent:+.0f} %)")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    print(markdown(run_variants()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
