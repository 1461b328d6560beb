"""A direct numpy transcription of eqs. 2-26, for checking and as the benchmark baseline.

This is the right-hand side "written the obvious way": the linkage (eqs. 2-5) solved with
``scipy.optimize.fsolve`` at every call and its rates and accelerations from 4x4 linear
solves, the fin point's Jacobian assembled as arrays, the full 4x4 mass matrix (with the
fin's added mass of eq. 18) solved with ``numpy.linalg.solve``. It shares no code with
ucika_ros/model/dynamics.py or linkage.py, so the test suite uses it to check the fast
path, and the benchmarks (benchmarks/bench_model.py, benchmarks/run_all.py) time
``scipy.integrate.solve_ivp(method="RK45")`` on it. It lives with the tests, not in the
installed package: ``from reference_model import ReferenceModel`` (test/ on sys.path).

Same readings as the model's default parameters (world-frame drag, eq. 26's lever arm
from M, absolute fin inertia); docs/model.md.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import fsolve

from ucika_ros.model.parameters import Parameters

__all__ = ["ReferenceModel"]


def _e(angle):
    return np.array([np.cos(angle), np.sin(angle)])


def _perp(angle):
    return np.array([-np.sin(angle), np.cos(angle)])


class ReferenceModel:
    def __init__(self, params: Parameters):
        p = params
        if (p["interpretation.drag_frame"], p["interpretation.fin_moment_arm"], p["interpretation.fin_inertia"]) != (
                "world", "centre_of_mass", "absolute"):
            raise ValueError("the reference transcription implements the default readings only")
        self.p = p
        self.lengths = np.array([p["linkage.mo"], p["linkage.oc"], p["linkage.cf"], p["linkage.fg"]])
        rho = p["fluid.density"]
        self.kx = 0.5 * p["drag.cx"] * rho * p["body.area_x"]
        self.ky = 0.5 * p["drag.cy"] * rho * p["body.area_y"]
        l0, l1 = p["body.nose_length"], float(self.lengths[:3].sum())
        self.kyaw = p["drag.cyaw"] * rho * ((l0 - l1) ** 4 / l1 + l1 ** 3) * p["body.area_y"] / 8.0
        self.lift = 2 * np.pi * rho * p["fin.span"] * p["fin.half_chord"]
        self.added = np.pi * rho * p["fin.span"] * p["fin.half_chord"] ** 2
        self._guess = np.array([0.162, 0.08, 0.0, 0.0])

    # eqs. 2-5 and their first and second time derivatives
    def linkage(self, t1, w1, a1):
        p = self.p
        ob, oc, de, ec = p["linkage.ob"], p["linkage.oc"], p["linkage.de"], p["linkage.ec"]

        def residual(q):
            db, do, t2, t3 = q
            return [do - db * np.cos(t2) + ob * np.cos(t1),
                    db * np.sin(t2) - ob * np.sin(t1),
                    ec * np.cos(t3) - do + de * np.cos(t2) - oc * np.cos(t1),
                    ec * np.sin(t3) + de * np.sin(t2) - oc * np.sin(t1)]

        q = fsolve(residual, [0.162, 0.08, 0.5 * t1, 2.1 * t1], xtol=1e-12)
        db, do, t2, t3 = q
        jac = np.array([[-np.cos(t2), 1.0, db * np.sin(t2), 0.0],
                        [np.sin(t2), 0.0, db * np.cos(t2), 0.0],
                        [0.0, -1.0, -de * np.sin(t2), -ec * np.sin(t3)],
                        [0.0, 0.0, de * np.cos(t2), ec * np.cos(t3)]])
        d_theta1 = np.array([-ob * np.sin(t1), -ob * np.cos(t1), oc * np.sin(t1), -oc * np.cos(t1)])
        qd = np.linalg.solve(jac, -d_theta1 * w1)
        dbd, _, w2, w3 = qd
        quad = np.array([
            2 * dbd * np.sin(t2) * w2 + db * np.cos(t2) * w2 ** 2 - ob * np.cos(t1) * w1 ** 2,
            2 * dbd * np.cos(t2) * w2 - db * np.sin(t2) * w2 ** 2 + ob * np.sin(t1) * w1 ** 2,
            -ec * np.cos(t3) * w3 ** 2 - de * np.cos(t2) * w2 ** 2 + oc * np.cos(t1) * w1 ** 2,
            -ec * np.sin(t3) * w3 ** 2 - de * np.sin(t2) * w2 ** 2 + oc * np.sin(t1) * w1 ** 2])
        qdd = np.linalg.solve(jac, -(d_theta1 * a1 + quad))
        return t3, w3, qdd[3]

    # eqs. 9-26
    def derivatives(self, state, sample):
        x, y, yaw, fin, vx, vy, wyaw, wfin = state
        t1, w1, a1 = sample
        t3, w3, a3 = self.linkage(t1, w1, a1)
        mo, oc, cf, fg = self.lengths
        angles = np.array([yaw, yaw + t1, yaw + t3, yaw + fin])
        rates = np.array([wyaw, wyaw + w1, wyaw + w3, wyaw + wfin])
        tail_acc = np.array([0.0, a1, a3, 0.0])  # angular accelerations not in q''
        e = np.array([_e(a) for a in angles])
        ep = np.array([_perp(a) for a in angles])
        r_mg = -(self.lengths[:, None] * e).sum(axis=0)
        # G = (x, y) + r_mg; Jacobian of G in q = (x, y, yaw, fin)
        jac = np.zeros((2, 4))
        jac[:, 0] = [1.0, 0.0]
        jac[:, 1] = [0.0, 1.0]
        jac[:, 2] = -(self.lengths[:, None] * ep).sum(axis=0)
        jac[:, 3] = -fg * ep[3]
        v_g = np.array([vx, vy]) - (self.lengths[:, None] * rates[:, None] * ep).sum(axis=0)
        a_g0 = (self.lengths[:, None] * (rates[:, None] ** 2 * e - tail_acc[:, None] * ep)).sum(axis=0)
        t_fin, n_fin = e[3], ep[3]
        u_sin = -v_g @ n_fin          # U sin(alpha)
        u_cos = v_g @ t_fin           # U cos(alpha)
        f_lift = self.lift * u_sin * u_cos                              # eq. 17
        f_inertia0 = self.added * (rates[3] * u_cos - a_g0 @ n_fin)     # eq. 18, known part
        inertia_row = -self.added * (n_fin @ jac)                       # eq. 18, times q''
        # eqs. 14-16 (world-frame velocities, opposing the motion)
        drag = np.array([self.kx * vx * abs(vx), self.ky * vy * abs(vy), self.kyaw * wyaw * abs(wyaw)])
        lever = r_mg[0] * n_fin[1] - r_mg[1] * n_fin[0]
        w = np.array([n_fin[0], n_fin[1], lever, lever])
        mass = np.array([[self.p["body.mass"], 0, 0, 0],
                         [0, self.p["body.mass"], 0, 0],
                         [0, 0, self.p["body.yaw_inertia"], 0],
                         [0, 0, self.p["fin.inertia"], self.p["fin.inertia"]]], dtype=float)
        spring = self.p["fin.spring_stiffness"] * (fin - t3) + self.p["fin.damping"] * (wfin - w3)
        rhs = (f_lift + f_inertia0) * w - np.array([drag[0], drag[1], drag[2], spring])
        matrix = mass - np.outer(w, inertia_row)
        acc = np.linalg.solve(matrix, rhs)
        return np.concatenate([[vx, vy, wyaw, wfin], acc])
