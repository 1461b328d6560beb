"""Design optimisation of UC-Ika 1: the paper's next step ("optimise the dynamic system based on
the swimming efficiency of the robot"), on the model of ``ucika_ros.model``.

Problem. Design variables are numeric model parameters (or ``frequency``, the tail-beat
frequency in Hz, which sets ``scenario.torque`` through eq. 22) within bounds; everything else
comes from the base parameter set (a profile or a params file). One objective is maximised
(or minimised: cost of transport), or two are traded off on a Pareto front.

Evaluation. One design is one run from rest (``ucika_ros.model.simulate``) long enough to reach
the limit cycle: it starts at ``EvalSettings.duration`` and is doubled, up to ``max_duration``,
until it meets the settling rule of ``analysis.steady`` (the period-averaged speed changes by
at most 0.2 % across the cruising window, the last ``periods`` tail-beat periods) and the cruise
speed and the efficiency over that window differ by less than ``drift_tolerance`` from those
over the same window ending at half the run; a design that does not is infeasible (``model``),
its error naming ``--max-duration``. Metrics over that window (``analysis.metrics``), powers from the model's
power budget (``model.power``; see ``power_metrics``), sampled at whole samples per period.

Constraints (margins: >= 0 feasible, < 0 violated; every one is computed and reported for
every design, none is clipped):

linkage      the tail linkage closes over the whole stroke: 1 - A / theta1_max (eqs. 2-5)
stall        the fin's angle of attack (eq. 19) stays below the stall angle for at least a
             fraction ``stall_fraction`` of the cycle: (fraction below) - stall_fraction
fin_joint    the fin's twist at its joint F, |fin_angle - theta3|, stays within its limit
theta3       |theta3| (link 3, eqs. 2-5) stays within its limit
motor_torque the motor torque lies within eq. 22's range [0, stall torque]
model        the run succeeded, reached the limit cycle and every objective is defined

Optimiser. ``scipy.optimize.differential_evolution`` on the variables scaled to [0, 1], with
the constraints as a ``NonlinearConstraint`` (scipy's feasibility rules: a feasible design
beats an infeasible one, two infeasible ones compare by their total violation), vectorised so
that a whole generation is simulated in one parallel batch; then a local polish by COBYQA
(``scipy.optimize.minimize``: derivative-free, bounds and nonlinear constraints), because
DE's own polish (L-BFGS-B / trust-constr with finite-difference gradients) differentiates the
adaptive integrator's step noise. Two objectives: the epsilon-constraint method, one
constrained DE + polish per point of the front (see ``optimize``).

Evaluations run in this process, on a local process pool or on a Dask cluster
(``analysis.parallel``), and are cached by design: every finished evaluation is appended to
the checkpoint file (JSON lines), and a resumed run replays the same seeded search, taking
finished designs from the file.

Modules: ``problem`` (objectives, variables, limits, settings, :class:`Problem`), ``design``
(one evaluation of a UC-Ika 1 design on the model, :func:`model_problem`), ``checkpoint``,
``search`` (the optimiser and the analysis at the optimum) and ``report`` (the files written).
"""

from .checkpoint import CheckpointError
from .design import evaluate_design, model_problem, power_metrics
from .problem import (
    CONSTRAINTS,
    OBJECTIVES,
    DesignVariable,
    EvalSettings,
    Limits,
    Objective,
    Problem,
    design_parameters,
    parse_objectives,
    parse_variable,
)
from .report import write_outputs
from .search import OptimizationResult, optimize

__all__ = [
    "Objective",
    "OBJECTIVES",
    "parse_objectives",
    "DesignVariable",
    "parse_variable",
    "Limits",
    "EvalSettings",
    "CONSTRAINTS",
    "Problem",
    "model_problem",
    "design_parameters",
    "evaluate_design",
    "power_metrics",
    "OptimizationResult",
    "optimize",
    "write_outputs",
    "CheckpointError",
]
