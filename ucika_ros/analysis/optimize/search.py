"""The search: differential evolution with a COBYQA polish per objective (epsilon-constraint
for a front), the evaluation cache, and the analysis at the optimum (sensitivity, slices,
constraint costs)."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..errors import AnalysisError
from ..parallel import Backend, run_progress
from .checkpoint import Checkpoint
from .problem import CONSTRAINTS, ZERO_REFERENCES, Objective, Problem, finite, margin, parameter_values


class Evaluator:
    """Evaluations by design, cached; new ones run on the backend in one batch per call."""

    def __init__(
        self,
        problem: Problem,
        backend: Backend,
        checkpoint: Checkpoint | None,
        bar,
        on_evaluation: Callable[[dict], None] | None = None,
    ):
        self.problem = problem
        self.backend = backend
        self.checkpoint = checkpoint
        self.bar = bar
        self.cache: dict[tuple[float, ...], dict] = dict(checkpoint.rows) if checkpoint else {}
        self.order: list[tuple[float, ...]] = []  # designs of this run, first request first
        self.seen: set[tuple[float, ...]] = set()
        self.replayed = 0
        self.computed = 0
        self.extra = 0  # evaluations outside the design cache (robustness)
        self.on_evaluation = on_evaluation

    @staticmethod
    def key(x: Sequence[float]) -> tuple[float, ...]:
        return tuple(float(v) for v in x)

    def rows(self, xs: Sequence[Sequence[float]]) -> list[dict]:
        keys = [self.key(x) for x in xs]
        missing = []
        for k in keys:
            if k not in self.seen:
                self.seen.add(k)
                self.order.append(k)
                if k in self.cache:
                    self.replayed += 1
                    self.bar.update(1)
                else:
                    missing.append(k)
        unique = list(dict.fromkeys(missing))
        if unique:
            items = [self.problem.values(k) for k in unique]
            for i, row in self.backend.map(self.problem.evaluate, items, *self.problem.context):
                self.cache[unique[i]] = row
                self.computed += 1
                if self.checkpoint is not None:
                    self.checkpoint.add(unique[i], row)
                self.bar.update(1)
                if self.on_evaluation is not None:
                    self.on_evaluation(row)
        return [self.cache[k] for k in keys]

    def row(self, x: Sequence[float]) -> dict:
        return self.rows([x])[0]

    def evaluate(self, items: Sequence[dict]) -> list[dict]:
        """Rows of value sets that are not designs of the problem (not cached, not on file)."""
        out: list[dict | None] = [None] * len(items)
        for i, row in self.backend.map(self.problem.evaluate, list(items), *self.problem.context):
            out[i] = row
            self.extra += 1
            self.bar.update(1)
        return out

    @property
    def count(self) -> int:
        return len(self.order)


# ---------------------------------------------------------------------------------- optimiser
@dataclass
class SearchRun:
    """One constrained single-objective search (DE + polish) of the run."""

    label: str
    objective: str
    epsilon: tuple[str, float] | None  # (objective name, bound it must meet or beat)
    best: dict | None  # row with "x"
    evaluations: int
    generations: int
    polish_evaluations: int
    history: list[tuple[int, float]]  # (evaluations so far, best feasible value)
    message: str


@dataclass
class OptimizationResult:
    problem: Problem
    runs: list[SearchRun]
    best: dict | None  # single objective: the optimum (row with "x", "values")
    front: list[dict]  # two objectives: the front's designs (epsilon optima)
    nondominated: list[dict]  # two objectives: every feasible non-dominated evaluation
    baseline: dict | None
    evaluations: list[dict]  # every design of the run, in order of first request
    search_evaluations: int
    analysis_evaluations: int
    replayed: int
    sensitivity: list[dict]
    slices: dict[str, list[dict]]
    constraint_costs: list[dict]
    backend: str
    wall_time: float
    seed: int
    budget: int
    notes: list[str] = field(default_factory=list)
    robustness: list[dict] = field(default_factory=list)

    @property
    def objectives(self) -> list[Objective]:
        return self.problem.objectives


def with_x(problem: Problem, x: Sequence[float], row: dict) -> dict:
    out = dict(row)
    out["x"] = [float(v) for v in x]
    out["values"] = problem.values(x)
    out["feasible"] = problem.feasible(row)
    out["violation"] = problem.violation(row)
    return out


def _search(
    problem: Problem,
    ev: Evaluator,
    objective: Objective,
    budget_end: int,
    popsize: int,
    polish_budget: int,
    seed: int,
    label: str,
    epsilon: tuple[Objective, float, float] | None = None,
    extra_margins: Callable[[dict], dict[str, float]] | None = None,
    x0: Sequence[float] | None = None,
    de: bool = True,
    seeds: Sequence[Sequence[float]] = (),
) -> SearchRun:
    """Differential evolution then COBYQA, minimising the objective's energy on the unit cube.

    The search stops when the run's evaluation count would pass ``budget_end`` (a generation is
    never cut: DE's path must not depend on how many designs were already cached).
    ``epsilon`` = (objective, bound, scale): that objective must meet or beat the bound.
    ``extra_margins(row)`` adds or overrides margins (constraint-cost studies)."""
    from scipy.optimize import NonlinearConstraint, differential_evolution, minimize

    variables = problem.variables
    n = len(variables)
    lows = np.array([v.low for v in variables])
    spans = np.array([v.span for v in variables])

    def to_x(u: np.ndarray) -> np.ndarray:
        return lows + np.clip(u, 0.0, 1.0) * spans

    def margins(row: dict) -> list[float]:
        values = {c: margin(row, c) for c in problem.constraints}
        if extra_margins is not None:
            values.update(extra_margins(row))
        if any(row.get(o.column) is None for o in problem.objectives):
            values["model"] = min(values.get("model", -1.0), -1.0)
        if epsilon is not None:
            obj2, bound, scale = epsilon
            v = row.get(obj2.column)
            values["epsilon"] = -1.0 if v is None else (v - bound if obj2.maximise else bound - v) / scale
        return [v if math.isfinite(v) else -1.0 for v in values.values()]

    def violation(row: dict) -> float:
        return float(sum(max(0.0, -m) for m in margins(row)))

    def energy_of(row: dict) -> float:
        v = row.get(objective.column)
        return objective.energy(float(v)) if v is not None and math.isfinite(float(v)) else 1e300

    history: list[tuple[int, float]] = []
    state = {"best": None, "best_key": None}

    def consider(x: np.ndarray, row: dict) -> None:
        if violation(row) == 0.0 and energy_of(row) < 1e300:
            if state["best"] is None or energy_of(row) < energy_of(state["best"]):
                state["best"], state["best_key"] = row, ev.key(x)
                history.append((ev.count, float(row[objective.column])))
                ev.bar.set_postfix_str(f"{objective.name} {row[objective.column]:.4g}", refresh=False)

    def batch(u_cols: np.ndarray) -> tuple[np.ndarray, list[dict]]:
        u = np.atleast_2d(np.asarray(u_cols, dtype=float).T) if np.ndim(u_cols) > 1 else np.atleast_2d(u_cols)
        xs = [to_x(ui) for ui in u]
        rows = ev.rows(xs)
        for x, r in zip(xs, rows):
            consider(x, r)
        return np.array(xs), rows

    def de_energy(u_cols):  # vectorised: (N, S) -> (S,)
        _, rows = batch(u_cols)
        return np.array([energy_of(r) for r in rows])

    def de_constraints(u_cols):  # vectorised: (N, S) -> (M, S) margins, feasible >= 0
        _, rows = batch(u_cols)
        out = np.array([margins(r) for r in rows]).T
        return out if np.ndim(u_cols) > 1 else out[:, 0]

    generations = 0
    message = ""
    start_count = ev.count
    members = max(5, popsize * n)
    if polish_budget < 2 * n + 3 or (de and budget_end - ev.count - polish_budget < 2 * members):
        polish_budget = 0  # too few for COBYQA's first model: DE gets them
    de_end = budget_end - polish_budget  # the polish's share is kept back
    if de:
        if de_end - ev.count < members:
            raise AnalysisError(
                f"the budget leaves {de_end - ev.count} evaluations for '{label}', less than "
                f"one population of {members} (popsize {popsize} x {n} variables): give a larger "
                "--budget or a smaller --popsize"
            )

        def stop(intermediate_result=None):
            nonlocal generations
            generations += 1
            # Without a feasible design there is nothing to polish: DE may use the polish's share.
            return ev.count + members > (de_end if state["best"] is not None else budget_end)

        res = differential_evolution(
            de_energy,
            [(0.0, 1.0)] * n,
            constraints=[NonlinearConstraint(de_constraints, 0.0, np.inf)],
            popsize=popsize,
            maxiter=100000,
            tol=1e-3,
            atol=0.0,
            mutation=(0.5, 1.0),
            recombination=0.7,
            rng=seed,
            polish=False,
            init=_initial_population(members, n, seed, seeds),
            updating="deferred",
            vectorized=True,
            callback=stop,
            x0=x0,
        )
        message = str(res.message)
    elif x0 is not None:
        batch(np.asarray(x0, dtype=float))  # the local search starts from a known design
    polish_start = ev.count
    left = min(polish_budget, budget_end - ev.count)
    if state["best"] is not None and left >= 2 * n + 2:
        start = (np.array(state["best_key"]) - lows) / spans

        def fun(u):
            return energy_of(batch(u)[1][0])

        def cons(u):
            return np.array(margins(batch(u)[1][0]))

        # COBYQA counts objective calls; a design it revisits is cached, so the run's count
        # grows by at most `left`.
        minimize(
            fun,
            start,
            method="COBYQA",
            bounds=[(0.0, 1.0)] * n,
            constraints=[NonlinearConstraint(cons, 0.0, np.inf)],
            options={"maxfev": left, "initial_tr_radius": 0.05, "final_tr_radius": 1e-4},
        )
        message += "; polished (COBYQA)"
    elif state["best"] is None:
        message += "; no feasible design found"
    best = None
    if state["best"] is not None:
        best = with_x(problem, state["best_key"], state["best"])
    return SearchRun(
        label=label,
        objective=objective.name,
        epsilon=None if epsilon is None else (epsilon[0].name, float(epsilon[1])),
        best=best,
        evaluations=ev.count - start_count,
        generations=generations,
        polish_evaluations=ev.count - polish_start,
        history=history,
        message=message.strip("; "),
    )


def _initial_population(members: int, n: int, seed: int, seeds: Sequence[Sequence[float]]) -> np.ndarray:
    """A Latin hypercube on the unit cube; up to half of it replaced by known good designs."""
    from scipy.stats import qmc

    pop = qmc.LatinHypercube(d=n, rng=np.random.default_rng(seed)).random(members)
    for i, x in enumerate(list(seeds)[: members // 2]):
        pop[i] = np.clip(x, 0.0, 1.0)
    return pop


def _nondominated(rows: Sequence[dict], objectives: Sequence[Objective]) -> list[dict]:
    """Rows no other row beats in both objectives (ties kept once), sorted by the first."""
    pts = [(tuple(o.energy(float(r[o.column])) for o in objectives), r) for r in rows]
    pts.sort(key=lambda p: p[0])
    front, best_second = [], math.inf
    for e, r in pts:
        if e[1] < best_second:
            front.append(r)
            best_second = e[1]
    return front


def _knee(front: Sequence[dict], objectives: Sequence[Objective]) -> dict:
    """The front design nearest the utopia point, objectives normalised over the front."""
    e = np.array([[o.energy(float(r[o.column])) for o in objectives] for r in front])
    span = np.where(np.ptp(e, axis=0) > 0, np.ptp(e, axis=0), 1.0)
    d = np.linalg.norm((e - e.min(axis=0)) / span, axis=1)
    return front[int(np.argmin(d))]


def _sensitivity(
    problem: Problem, ev: Evaluator, best: dict, objectives: Sequence[Objective], step: float = 0.01
) -> list[dict]:
    """Central differences at the optimum (one-sided at a bound), step = ``step`` x the range."""
    x = np.array(best["x"])
    plans = []
    for i, v in enumerate(problem.variables):
        h = step * v.span
        hi, lo = min(x[i] + h, v.high), max(x[i] - h, v.low)
        xp, xm = x.copy(), x.copy()
        xp[i], xm[i] = hi, lo
        plans.append((i, v, xp, xm))
    rows = ev.rows([p for _, _, xp, xm in plans for p in (xp, xm)])
    out = []
    for k, (i, v, xp, xm) in enumerate(plans):
        rp, rm = rows[2 * k], rows[2 * k + 1]
        entry = {
            "variable": v.name,
            "unit": v.unit,
            "value": float(x[i]),
            "low": v.low,
            "high": v.high,
            "at_bound": "lower"
            if x[i] <= v.low + 1e-9 * v.span
            else ("upper" if x[i] >= v.high - 1e-9 * v.span else ""),
            "feasible_around": bool(problem.feasible(rp) and problem.feasible(rm)),
        }
        for o in objectives:
            fp, fm, f0 = rp.get(o.column), rm.get(o.column), best.get(o.column)
            if fp is None or fm is None or f0 is None:
                entry[o.name] = None
                continue
            d = (float(fp) - float(fm)) / (xp[i] - xm[i])
            entry[o.name] = {
                "derivative": d,
                "per_percent_of_range": d * 0.01 * v.span,
                "elasticity": d * x[i] / f0 if f0 else None,
            }
        out.append(entry)
    return out


def _slices(problem: Problem, ev: Evaluator, best: dict, points: int) -> dict[str, list[dict]]:
    if points < 2:
        return {}
    x = np.array(best["x"])
    plans = []
    for i, v in enumerate(problem.variables):
        for value in np.linspace(v.low, v.high, points):
            xi = x.copy()
            xi[i] = value
            plans.append((v.name, xi))
    rows = ev.rows([p for _, p in plans])
    out: dict[str, list[dict]] = {}
    for (name, xi), row in zip(plans, rows):
        out.setdefault(name, []).append(with_x(problem, xi, row))
    return out


#: Largest --budget: 10^6 evaluations of the model take days on one machine.
MAX_BUDGET = 1_000_000

#: The relative change of each uncertain coefficient in the robustness table.
ROBUSTNESS_STEP = 0.5


def _robustness(problem: Problem, ev: Evaluator, best: dict, step: float = ROBUSTNESS_STEP) -> list[dict]:
    """The optimum re-evaluated with each uncertain coefficient moved by -step and +step
    (relative), one evaluation each, everything else as it is: how far the optimum's objectives
    rest on coefficients the model does not know well."""
    from ucika_ros.model.parameters import PARAMETER_SPECS, ParameterError

    specs = {s.name: s for s in PARAMETER_SPECS}
    values = parameter_values(problem.base)
    design = dict(best["values"])
    plans, out = [], []
    for label, name in problem.uncertain:
        entry = {"coefficient": label, "parameter": name, "value": None, "rows": {}, "note": ""}
        out.append(entry)
        if name is None:
            entry["note"] = "not a parameter of this parameter set"
            continue
        value = float(design.get(name, values.get(name, math.nan)))
        entry["value"] = value
        centre = value
        reference = ZERO_REFERENCES.get(name)
        if value == 0.0 and reference is not None and finite(best.get(reference)) and best[reference] > 0:
            centre = float(best[reference])
            entry["note"] = f"0 at the optimum: moved about {reference} = {centre:.3g}"
        elif not math.isfinite(value) or value == 0.0:
            entry["note"] = f"{value:g} at the optimum: a relative change leaves it there"
            continue
        for sign in (-1, +1):
            moved = centre * (1.0 + sign * step)
            try:
                specs[name].validate(moved)
            except ParameterError as err:
                entry["rows"]["low" if sign < 0 else "high"] = {"value": moved, "error": str(err)}
                continue
            plans.append((entry, sign, moved, {**design, name: moved}))
    rows = ev.evaluate([item for *_, item in plans])
    for (entry, sign, moved, _), row in zip(plans, rows):
        entry["rows"]["low" if sign < 0 else "high"] = {
            "value": moved,
            "feasible": problem.feasible(row),
            "violated": [c for c in problem.constraints if not margin(row, c) >= 0.0],
            **{o.column: row.get(o.column) for o in problem.objectives},
            **{k: row.get(k) for k in ("froude_efficiency", "cruise_speed", "error") if k in row},
        }
    return out


# Constraints the model cannot be run beyond (relaxing them has no meaning).
_HARD = {
    "linkage": "the linkage does not close beyond it: no design exists there",
    "motor_torque": "eq. 22 has no operating point beyond it",
    "model": "a design that cannot be simulated has no objective",
}


def _constraint_costs(
    problem: Problem,
    ev: Evaluator,
    best: dict,
    objective: Objective,
    polish_budget: int,
    seed: int,
    relax: float = 0.1,
    active: float = 0.05,
) -> list[dict]:
    """What each constraint costs at the optimum: the objective when the constraint's margin is
    relaxed by ``relax`` (Lagrange-style: a finite-difference shadow price) and when it is dropped,
    each from a local re-optimisation (COBYQA from the optimum, ``polish_budget`` evaluations)."""
    out = []
    x0 = (np.array(best["x"]) - np.array([v.low for v in problem.variables])) / np.array(
        [v.span for v in problem.variables]
    )
    f0 = float(best[objective.column])
    for c in problem.constraints:
        at_best = margin(best, c)
        entry = {
            "constraint": c,
            "description": CONSTRAINTS.get(c, c),
            "margin": at_best,
            "active": at_best <= active,
            "objective": f0,
            "relaxed": None,
            "dropped": None,
            "shadow_price": None,
            "note": "",
        }
        if c in _HARD:
            entry["note"] = _HARD[c]
        elif not entry["active"]:
            # Complementary slackness: a constraint with slack has a zero multiplier.
            entry["relaxed"] = entry["dropped"] = f0
            entry["shadow_price"] = 0.0
            entry["note"] = f"inactive (margin > {active:g}): a small change of its limit changes nothing"
        else:
            for key, extra in (
                ("relaxed", lambda r, c=c: {c: margin(r, c) + relax}),
                ("dropped", lambda r, c=c: {c: 1.0}),
            ):
                run = _search(
                    problem,
                    ev,
                    objective,
                    ev.count + polish_budget,
                    popsize=1,
                    polish_budget=polish_budget,
                    seed=seed,
                    label=f"{c} {key}",
                    extra_margins=extra,
                    x0=x0,
                    de=False,
                )
                value = f0 if run.best is None else float(run.best[objective.column])
                entry[key] = value if objective.better(value, f0) else f0
            entry["shadow_price"] = (entry["relaxed"] - f0) / relax
            entry["note"] = f"local re-optimisation from the optimum ({polish_budget} evaluations each)"
        out.append(entry)
    return out


def optimize(
    problem: Problem,
    budget: int = 400,
    popsize: int = 8,
    polish_fraction: float = 0.15,
    front_points: int = 5,
    seed: int = 1,
    workers: int | None = None,
    scheduler=None,
    checkpoint: str | Path | None = None,
    progress: bool | None = None,
    slice_points: int = 9,
    constraint_costs: bool = True,
    connect_timeout: float = 10.0,
    on_evaluation: Callable[[dict], None] | None = None,
    robustness: bool = True,
) -> OptimizationResult:
    """Optimise ``problem`` within ``budget`` evaluations (DE + polish; see the module docstring).

    One objective: one search. Two: the epsilon-constraint method with ``front_points`` searches
    of ``budget / front_points`` evaluations each: the optimum of each objective alone (the ends
    of the front), then the first objective's optimum under "second objective at least as good as
    eps" for eps evenly between the ends. Unlike a weighted sum, it also finds the non-convex
    parts of a front, and every point is a constrained optimum with the same machinery as the
    single-objective search. Then, outside the budget: the baseline, the sensitivity and slices at
    the optimum (for a front: at its knee), the robustness table (``robustness``: each of the
    problem's uncertain coefficients moved by +-50 %) and the constraints' costs.
    """
    if budget < 1 or popsize < 1:
        raise AnalysisError("--budget and --popsize must be positive")
    if budget > MAX_BUDGET:
        raise AnalysisError(
            f"--budget {budget}: at most {MAX_BUDGET} evaluations (about 2 days at 0.16 s each)"
        )
    if seed < 0:
        raise AnalysisError(f"--seed {seed}: give 0 or more")
    if not 0 <= polish_fraction < 1:
        raise AnalysisError("the polish fraction must be in [0, 1)")
    two = len(problem.objectives) == 2
    if two and front_points < 2:
        raise AnalysisError("--front-points must be at least 2 (the two ends of the front)")
    started = time.perf_counter()
    header = {
        **problem.fingerprint(),
        "seed": seed,
        "popsize": popsize,
        "polish_fraction": polish_fraction,
        "front_points": front_points if two else None,
    }
    store = (
        Checkpoint(
            checkpoint,
            header,
            size=len(problem.variables),
            numeric=[o.column for o in problem.objectives]
            + [f"margin_{c}" for c in problem.constraints]
            + list(problem.numeric_columns),
        )
        if checkpoint is not None
        else None
    )
    backend = Backend(workers, scheduler, connect_timeout)
    bar = run_progress(budget, progress, "optimize")
    ev = Evaluator(problem, backend, store, bar, on_evaluation)
    notes = list(problem.notes)
    if store is not None and (store.rows or store.dropped):
        notes.append(
            f"resumed from {store.path}: {len(store.rows)} evaluations on file"
            + (f" ({store.torn} torn line(s) dropped)" if store.torn else "")
        )
        notes += store.notes()
    try:
        runs: list[SearchRun] = []
        searches = front_points if two else 1
        share = budget // searches

        def search(objective: Objective, k: int, label: str, epsilon=None) -> SearchRun:
            end = budget if k == searches else share * k
            polish = int(round(polish_fraction * share))
            # Later searches of a front start from the non-dominated designs found so far (or,
            # while none is feasible, from the least infeasible ones).
            seeds = []
            if k > 1:
                known = [with_x(problem, key, ev.cache[key]) for key in ev.order]
                feasible = [r for r in known if r["feasible"]]
                seeds = [
                    r["x"]
                    for r in (
                        _nondominated(feasible, problem.objectives)
                        if feasible
                        else sorted(known, key=lambda r: r["violation"])[: max(1, popsize)]
                    )
                ]
            run = _search(
                problem,
                ev,
                objective,
                end,
                popsize,
                polish,
                seed,
                label,
                epsilon,
                seeds=[[v.unscale(xi) for v, xi in zip(problem.variables, x)] for x in seeds],
            )
            runs.append(run)
            return run

        o1 = problem.objectives[0]
        first = search(o1, 1, f"max {o1.name}" if o1.maximise else f"min {o1.name}")
        best, front, nondominated = first.best, [], []
        if two:
            o2 = problem.objectives[1]
            search(o2, 2, f"{'max' if o2.maximise else 'min'} {o2.name}")

            def feasible_rows() -> list[dict]:
                return [with_x(problem, k, ev.cache[k]) for k in ev.order if problem.feasible(ev.cache[k])]

            def best_of(rows: list[dict], o: Objective) -> dict:
                return min(rows, key=lambda r: o.energy(float(r[o.column])))

            feasible = feasible_rows()
            if not feasible:
                notes.append("no feasible design in the searches for the two ends: no front")
            else:
                # eps runs between the ends: the best feasible design of each objective so far.
                a, b = (float(best_of(feasible, o)[o2.column]) for o in (o1, o2))
                scale = abs(b - a) or 1.0
                for j in range(1, front_points - 1):
                    eps = a + (b - a) * j / (front_points - 1)
                    search(
                        o1,
                        2 + j,
                        f"{o1.name} with {o2.name} {'>=' if o2.maximise else '<='} {eps:.4g}",
                        (o2, eps, scale),
                    )
                feasible = feasible_rows()
                optima = [r.best for r in runs if r.best is not None]
                # The front's ends: the best design of each objective over every search of the run.
                front = _nondominated(optima + [best_of(feasible, o) for o in (o1, o2)], problem.objectives)
                if len(front) < len(optima):
                    notes.append(
                        f"{len(optima) - len(front)} of the {len(optima)} epsilon-constraint optima are "
                        "dominated by another (a larger --budget would refine them); the front keeps the rest"
                    )
            nondominated = _nondominated(feasible, problem.objectives)
            best = _knee(front, problem.objectives) if front else None
        search_count = ev.count
        bar.total = bar.n  # the analysis below is not part of the budget
        baseline = None
        if problem.baseline is not None:
            bx = [problem.baseline[v.name] for v in problem.variables]
            baseline = with_x(problem, bx, ev.row(bx))
            if any(not v.low <= problem.baseline[v.name] <= v.high for v in problem.variables):
                notes.append("the baseline lies outside the bounds of a variable")
        sensitivity, slices, costs, robust = [], {}, [], []
        if best is not None:
            sensitivity = _sensitivity(problem, ev, best, problem.objectives)
            slices = _slices(problem, ev, best, slice_points)
            if robustness:
                robust = _robustness(problem, ev, best)
            if constraint_costs:
                ref = first.best if two else best
                n = len(problem.variables)
                local = max(2 * n + 4, min(8 * n, int(round(polish_fraction * share))))
                costs = _constraint_costs(problem, ev, ref, o1, local, seed)
    finally:
        bar.close()
        backend.close()
        if store is not None:
            store.close()
    evaluations = [with_x(problem, k, ev.cache[k]) for k in ev.order]
    return OptimizationResult(
        problem=problem,
        runs=runs,
        best=best,
        front=front,
        nondominated=nondominated,
        baseline=baseline,
        evaluations=evaluations,
        search_evaluations=search_count,
        analysis_evaluations=ev.count - search_count + ev.extra,
        replayed=ev.replayed,
        sensitivity=sensitivity,
        slices=slices,
        constraint_costs=costs,
        robustness=robust,
        backend=backend.name,
        wall_time=time.perf_counter() - started,
        seed=seed,
        budget=budget,
        notes=notes,
    )
