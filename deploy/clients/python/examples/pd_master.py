#!/usr/bin/env python3
"""A master that integrates the paper's planar two-link arm in NumPy under a P+d coupling
toward the remote slave, with the scenario's human operator holding it.

    python3 pd_master.py --join OUT/external.json [--k 150 --lam 1.2 --beta 0.15]

The arm is docs/model.md's (Table I from the scenario's [robot] keys; M, the Christoffel
C, viscous friction D), integrated with classical RK4 over `substeps` per step with the
control torque held, the hand re-evaluated at every stage. The controller is teleop's
`pd` (docs/controllers.md): with e = q − q_r, ė = q̇ − q̇_r toward the newest slave sample,

    τ = −Ŷθ̂0 − k(λe + βė) − k q̇ − Dλe,   Ŷθ̂0 = M̂(q)(λė) + Ĉ(q, q̇)(λe)

with θ̂ frozen at `controller.theta0`; without a remote sample (the safe behaviour, or
before the first one with `before_first_sample = "hold"`) e = ė = 0, so the arm only
damps itself (before the first one the library hands it the slave's initial state, the
start-up prior of teleop's default `"initial_state"`). The operator
([master.operator], docs/model.md) is a task-space spring-damper F_h = K_h(x_d − x) +
B_h(ẋ_d − ẋ) pulling the tip along the minimum-jerk path through its waypoints.

Each step logs the whole row: ddq, tau, tau_ext, theta (θ̂0), x, y, fx, fy, e_pc = 0.
"""

import math
import sys

import numpy as np

import teleop_client as tc
from teleop_client import cli


class Arm:
    """The two-link arm of Table I: θ = [α β ε], M, C, tip kinematics."""

    def __init__(self, robot: dict):
        g = robot.get
        l1, le = g("l1_m", 1.0), g("le_m", 2.0)
        m1, me = g("m1_kg", 1.0), g("me_kg", 3.0)
        lc1, lce = g("lc1_m", 0.5), g("lce_m", 1.0)
        i1, ie = g("i1_kg_m2", 1.0 / 12.0), g("ie_kg_m2", 0.4)
        self.l1, self.le = l1, le
        self.theta = np.array([i1 + m1 * lc1**2 + ie + me * lce**2 + me * l1**2, ie + me * lce**2, me * l1 * lce])
        self.D = np.diag(np.array(g("friction_nms_per_rad", [0.0, 0.0]), dtype=float))
        self.a, self.b, self.e = (float(v) for v in self.theta)
        self.d1, self.d2 = float(self.D[0, 0]), float(self.D[1, 1])

    @staticmethod
    def inertia(theta, q):
        a, b, e = theta
        c2 = math.cos(q[1])
        m12 = b + e * c2
        return np.array([[a + 2.0 * e * c2, m12], [m12, b]])

    @staticmethod
    def coriolis(theta, q, dq):
        h = theta[2] * math.sin(q[1])
        return np.array([[-h * dq[1], -h * (dq[0] + dq[1])], [h * dq[0], 0.0]])

    def ddq(self, q, dq, tau):
        """M⁻¹(τ − C q̇ − D q̇), the 2×2 solve in closed form (this runs 4× per RK4 step)."""
        a, b, e = self.a, self.b, self.e
        s2, c2 = math.sin(q[1]), math.cos(q[1])
        m11, m12 = a + 2.0 * e * c2, b + e * c2
        h = e * s2
        v0, v1 = dq[0], dq[1]
        r0 = tau[0] + h * v1 * v0 + h * (v0 + v1) * v1 - self.d1 * v0
        r1 = tau[1] - h * v0 * v0 - self.d2 * v1
        det = m11 * b - m12 * m12
        return np.array([(b * r0 - m12 * r1) / det, (m11 * r1 - m12 * r0) / det])

    def tip(self, q):
        s1, c1 = math.sin(q[0]), math.cos(q[0])
        s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
        p = np.array([self.l1 * c1 + self.le * c12, self.l1 * s1 + self.le * s12])
        J = np.array([[-self.l1 * s1 - self.le * s12, -self.le * s12], [self.l1 * c1 + self.le * c12, self.le * c12]])
        return p, J


class Hand:
    """[master.operator]: F_h = K_h (x_d − x) + B_h (ẋ_d − ẋ), x_d on minimum-jerk segments."""

    def __init__(self, op: dict):
        self.enabled = bool(op.get("enabled", False))
        self.K = float(op.get("stiffness_n_per_m", 200.0))
        self.B = float(op.get("damping_ns_per_m", 40.0))
        self.path = [(w["t_s"], np.array([w["x_m"], w["y_m"]], dtype=float)) for w in op.get("path", [])]

    def intention(self, t):
        p = self.path
        if not p:
            return np.zeros(2), np.zeros(2)
        if t <= p[0][0]:
            return p[0][1], np.zeros(2)
        for (ta, pa), (tb, pb) in zip(p, p[1:]):
            if t < tb:
                span = tb - ta
                s = (t - ta) / span
                g = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
                dg = 30.0 * s * s * (1.0 - s) * (1.0 - s) / span
                return pa + (pb - pa) * g, (pb - pa) * dg
        return p[-1][1], np.zeros(2)

    def force_torque(self, arm, t, q, dq):
        if not self.enabled:
            return np.zeros(2), np.zeros(2)
        p, J = arm.tip(q)
        pd, vd = self.intention(t)
        f = (pd - p) * self.K + (vd - J @ dq) * self.B
        return f, J.T @ f


class PdMaster:
    def __init__(self, side: tc.Side, k=None, lam=None, beta=None):
        scn = side.scenario
        ctrl = scn.section("controller")
        self.arm = Arm(scn.section("robot"))
        self.hand = Hand(scn.section("master.operator"))
        self.theta0 = np.array(ctrl.get("theta0", [4.1, 1.9, 1.7]), dtype=float)
        per_joint = lambda v: np.full(2, float(v)) if not isinstance(v, list) else np.array(v, dtype=float)
        self.k = per_joint(ctrl.get("k", 150.0) if k is None else k)
        self.lam = per_joint(ctrl.get("lambda", 1.2) if lam is None else lam)
        self.beta = per_joint(ctrl.get("beta", 0.15) if beta is None else beta)
        deg = lambda v: np.radians(np.array(v if v else [0.0, 0.0], dtype=float))
        m = scn.section("master")
        self.q, self.dq = deg(m.get("q0_deg", [])), deg(m.get("dq0_deg_s", []))
        self.dt = side.dt_s
        self.substeps = int(scn.raw.get("substeps", 1))

    def torque(self, q, dq, remote):
        if remote is None:
            return -self.k * dq
        qr, dqr = remote
        lam_e, lam_de = self.lam * (q - qr), self.lam * (dq - dqr)
        y_theta = Arm.inertia(self.theta0, q) @ lam_de + Arm.coriolis(self.theta0, q, dq) @ lam_e
        e, de = q - qr, dq - dqr
        return -y_theta - self.k * (self.lam * e + self.beta * de) - self.k * dq - self.arm.D @ lam_e

    def __call__(self, tick: tc.Tick) -> tc.Sample:
        q, dq, t = self.q, self.dq, tick.t_s
        r = tick.remote
        remote = None if r is None else (np.array(r.q), np.array(r.dq))
        tau = self.torque(q, dq, remote)
        f, tau_ext = self.hand.force_torque(self.arm, t, q, dq)
        ddq = self.arm.ddq(q, dq, tau + tau_ext)
        p, _ = self.arm.tip(q)
        log = {
            "ddq1": ddq[0], "ddq2": ddq[1], "tau1": tau[0], "tau2": tau[1],
            "tau_ext1": tau_ext[0], "tau_ext2": tau_ext[1],
            "theta1": self.theta0[0], "theta2": self.theta0[1], "theta3": self.theta0[2],
            "x": p[0], "y": p[1], "fx": f[0], "fy": f[1], "e_pc": 0.0,
        }
        sample = tc.Sample(q.tolist(), dq.tolist(), log)
        self.q, self.dq = self.integrate(q, dq, t, tau)
        return sample

    def integrate(self, q, dq, t, tau):
        """RK4 over `substeps`, τ held, the hand re-evaluated at every stage."""
        h = self.dt / self.substeps

        arm, hand = self.arm, self.hand
        if hand.enabled:
            def f(t, q, dq):
                return dq, arm.ddq(q, dq, tau + hand.force_torque(arm, t, q, dq)[1])
        else:
            def f(t, q, dq):
                return dq, arm.ddq(q, dq, tau)

        for i in range(self.substeps):
            t0 = t + i * h
            k1q, k1v = f(t0, q, dq)
            k2q, k2v = f(t0 + h / 2, q + h / 2 * k1q, dq + h / 2 * k1v)
            k3q, k3v = f(t0 + h / 2, q + h / 2 * k2q, dq + h / 2 * k2v)
            k4q, k4v = f(t0 + h, q + h * k3q, dq + h * k3v)
            q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
            dq = dq + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        return q, dq


def main() -> int:
    p = cli.parser(__doc__.split("\n\n")[0])
    p.add_argument("--k", type=float, help="k, N·m·s/rad (default: the scenario's controller.k)")
    p.add_argument("--lam", type=float, help="λ, 1/s (default: controller.lambda)")
    p.add_argument("--beta", type=float, help="β, s (default: controller.beta)")
    args = p.parse_args()

    def make(side):
        if side.role != "master":
            raise tc.TeleopError(f"the join file is for the {side.role}; this example plays the master")
        if side.joints != 2:
            raise tc.TeleopError("this example models the paper's two-link arm only")
        return PdMaster(side, args.k, args.lam, args.beta)

    return cli.run(args, make)


if __name__ == "__main__":
    sys.exit(main())
