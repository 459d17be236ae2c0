#!/usr/bin/env python3
"""Straightforward NumPy re-implementation of `teleop sim` for free-motion ACGT scenarios.

This is the speed baseline of `teleop bench`: the same run as the Rust simulator
(common/core/src/{model,plant,side}.rs, control/, channel/pipeline.rs), written the way one would first write
it in Python: NumPy arrays for vectors and matrices, np.linalg.solve for the 3x3 solve of
the semi-implicit theta-hat update, and a plain Python loop over the control steps.
Nothing is vectorised across time and nothing is compiled (no numba, no Cython).

Scope: controller.kind = "acgt" with regressor "ideal" or "filtered"; free motion (no
operator, no wall); each channel direction a constant delay (fifo, no jitter, no loss, no
rate limit, no delay trace). Anything else is refused with an error.

Usage:
    python3 deploy/bench/numpy_baseline.py [--scenario FILE] [--regressor ideal|filtered]
                                           [--out DIR] [--no-write]

Writes DIR/master.csv and DIR/slave.csv with the columns of common/core/src/log.rs and prints
    loop_s=<simulation loop wall time, s>
    elapsed_s=<wall time since the script started, imports and CSV writing included, s>
"""

import time

T_START = time.perf_counter()

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import tomllib  # noqa: E402
from collections import deque  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

COLUMNS = [
    "t", "q1", "q2", "dq1", "dq2", "ddq1", "ddq2", "tau1", "tau2", "tau_ext1", "tau_ext2",
    "tr", "qr1", "qr2", "dqr1", "dqr2", "theta1", "theta2", "theta3", "x", "y", "fx", "fy",
    "e_pc",  # the passivity controller's energy: 0 for ACGT, the only controller here
]

# Defaults of the Rust `Default` impls (used for keys the TOML file leaves out).
ROBOT_DEFAULTS = {
    "l1_m": 1.0, "le_m": 2.0, "m1_kg": 1.0, "me_kg": 3.0, "lc1_m": 0.5, "lce_m": 1.0,
    "i1_kg_m2": 1.0 / 12.0, "ie_kg_m2": 2.0 / 5.0, "friction_nms_per_rad": [0.0, 0.0],
}
CONTROLLER_DEFAULTS = {
    "kind": "acgt", "regressor": "filtered", "theta0": [4.1, 1.9, 1.7], "k": 150.0,
    "lambda": 1.5, "beta": 0.2, "lambda_f": 20.0,
}
ACGT_DEFAULTS = {
    "mu": 1.0, "eta": 1.0, "xi2": 50.0, "alpha": 0.1, "delta": 1.0,
    "gamma_a": [1.0, 1.0, 1.0], "gamma_b": [0.5, 0.5, 0.5], "gamma_f": [1.0, 1.0, 1.0],
    "rho_nm": 0.5, "v_min_rad_s": 1e-3,
}


def round_half_away(x):
    """Rust's f64::round for the non-negative values used here."""
    return int(math.floor(x + 0.5))


def deg2rad(v):
    return np.array(v, dtype=float) * (math.pi / 180.0)


# --------------------------------------------------------------------------- model


class TwoLink:
    """The paper's two-link planar arm, theta = [alpha, beta, epsilon] (model.rs)."""

    def __init__(self, p):
        self.l1, self.le = p["l1_m"], p["le_m"]
        alpha = (p["i1_kg_m2"] + p["m1_kg"] * p["lc1_m"] * p["lc1_m"] + p["ie_kg_m2"]
                 + p["me_kg"] * p["lce_m"] * p["lce_m"] + p["me_kg"] * p["l1_m"] * p["l1_m"])
        beta = p["ie_kg_m2"] + p["me_kg"] * p["lce_m"] * p["lce_m"]
        eps = p["me_kg"] * p["l1_m"] * p["lce_m"]
        self.theta = np.array([alpha, beta, eps])
        self.D = np.diag(np.array(p["friction_nms_per_rad"], dtype=float))

    def inertia(self, q):
        a, b, e = self.theta
        c2 = math.cos(q[1])
        m12 = b + e * c2
        return np.array([[a + 2.0 * e * c2, m12], [m12, b]])

    def coriolis(self, q, dq):
        h = self.theta[2] * math.sin(q[1])
        return np.array([[-h * dq[1], -h * (dq[0] + dq[1])], [h * dq[0], 0.0]])

    def regressor(self, q, dq, v, a):
        """Y(q, dq, v, a) with Y theta = M(q) a + C(q, dq) v."""
        s2, c2 = math.sin(q[1]), math.cos(q[1])
        return np.array([
            [a[0], a[1], c2 * (2.0 * a[0] + a[1]) - s2 * (dq[1] * v[0] + (dq[0] + dq[1]) * v[1])],
            [0.0, a[0] + a[1], c2 * a[0] + s2 * dq[0] * v[0]],
        ])

    def momentum_regressor(self, q, dq):
        """Y1 with Y1 theta = M(q) dq."""
        c2 = math.cos(q[1])
        return np.array([
            [dq[0], dq[1], c2 * (2.0 * dq[0] + dq[1])],
            [0.0, dq[0] + dq[1], c2 * dq[0]],
        ])

    def coriolis_t_regressor(self, q, dq):
        """Y2 with Y2 theta = -C(q, dq)^T dq."""
        s2 = math.sin(q[1])
        return np.array([[0.0, 0.0, 0.0], [0.0, 0.0, s2 * dq[0] * (dq[0] + dq[1])]])

    def end_effector(self, q):
        q12 = q[0] + q[1]
        return np.array([self.l1 * math.cos(q[0]) + self.le * math.cos(q12),
                         self.l1 * math.sin(q[0]) + self.le * math.sin(q12)])

    def forward_dynamics(self, q, dq, tau):
        """M^-1 (tau - C dq - D dq), closed-form 2x2 solve as in model.rs."""
        m = self.inertia(q)
        rhs = tau - self.coriolis(q, dq) @ dq - self.D @ dq
        det = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
        return np.array([(m[1, 1] * rhs[0] - m[0, 1] * rhs[1]) / det,
                         (m[0, 0] * rhs[1] - m[1, 0] * rhs[0]) / det])


def rk4_step(model, q0, v0, dt, tau):
    """Classical RK4 with the control torque held (plant.rs; no external torque)."""
    h2 = 0.5 * dt
    a1 = model.forward_dynamics(q0, v0, tau)
    q2, v2 = q0 + v0 * h2, v0 + a1 * h2
    a2 = model.forward_dynamics(q2, v2, tau)
    q3, v3 = q0 + v2 * h2, v0 + a2 * h2
    a3 = model.forward_dynamics(q3, v3, tau)
    q4, v4 = q0 + v3 * dt, v0 + a3 * dt
    a4 = model.forward_dynamics(q4, v4, tau)
    s = dt / 6.0
    return (q0 + (v0 + v2 * 2.0 + v3 * 2.0 + v4) * s,
            v0 + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * s)


# --------------------------------------------------------------------------- control


class Foh:
    """Exact discretisation of z' = -a z + u over h, u linear between samples."""

    def __init__(self, a, h):
        self.decay = math.exp(-a * h)
        self.held = -math.expm1(-a * h) / a
        self.ramp = (h - self.held) / (a * h)

    def step(self, z, u0, u1):
        return z * self.decay + u0 * self.held + (u1 - u0) * self.ramp


class Identifier:
    """(Y, y) pairs with y = Y theta, and eq. (14)'s filtered P and R (control/identifier.rs)."""

    def __init__(self, kind, lambda_f, mu, eta, dt):
        self.kind = kind
        self.lf = lambda_f
        self.foh = Foh(lambda_f, dt)
        self.pr_decay = math.exp(-eta * dt)
        self.pr_gain = -mu * math.expm1(-eta * dt) / eta
        self.P = np.zeros((3, 3))
        self.R = np.zeros(3)
        self.filt = None  # (y1, y2, z1, z2, yf_tau, yf_ext, ext)
        self.prev = None  # (q, dq, tau_ext) of the previous step

    def observe(self, model, q, dq, tau_ext, ddq_prev, tau_prev):
        D = model.D
        if self.kind == "ideal":
            pair = None
            if self.prev is not None and ddq_prev is not None and tau_prev is not None:
                pq, pdq, pext = self.prev
                pair = (model.regressor(pq, pdq, pdq, ddq_prev), tau_prev + pext - D @ pdq)
            self.prev = (q, dq, tau_ext)
        else:
            lf, foh = self.lf, self.foh
            y1 = model.momentum_regressor(q, dq)
            y2 = model.coriolis_t_regressor(q, dq)
            ext = tau_ext - D @ dq
            if self.filt is not None and tau_prev is not None:
                fy1, fy2, fz1, fz2, fyf_tau, fyf_ext, fext = self.filt
                z1 = foh.step(fz1, fy1, y1)
                z2 = foh.step(fz2, fy2, y2)
                yf_tau = fyf_tau * foh.decay + tau_prev * (lf * foh.held)
                yf_ext = foh.step(fyf_ext, fext * lf, ext * lf)
            else:
                z1, z2 = y1 / lf, np.zeros((2, 3))
                yf_tau, yf_ext = np.zeros(2), np.zeros(2)
            self.filt = (y1, y2, z1, z2, yf_tau, yf_ext, ext)
            w = (y1 - z1 * lf + z2) * lf
            pair = (w, yf_tau + yf_ext)
        if pair is not None:
            y, yy = pair
            self.P = self.P * self.pr_decay + (y.T @ y) * self.pr_gain
            self.R = self.R * self.pr_decay + (y.T @ yy) * self.pr_gain
        return pair


class Acgt:
    """Bilateral::step for kind = "acgt" (control/mod.rs)."""

    def __init__(self, c, a, theta0, dt, contact_projection):
        self.lam, self.k, self.beta = c["lambda"], c["k"], c["beta"]
        self.a = a
        # A gain is one number for every parameter or a list of one per parameter.
        self.gamma_a, self.gamma_b, self.gamma_f = (
            np.broadcast_to(np.array(a[g], dtype=float), (3,)).copy()
            for g in ("gamma_a", "gamma_b", "gamma_f"))
        self.dt = dt
        self.theta = np.array(theta0, dtype=float)
        self.ident = Identifier(c["regressor"], c["lambda_f"], a["mu"], a["eta"], dt)
        self.contact_projection = contact_projection
        self.tau_prev = None

    def gradient(self, model, q, dq, tau_ext, ybar, s, e, de):
        if not self.contact_projection or np.linalg.norm(tau_ext) < self.a["rho_nm"]:
            return ybar.T @ s
        n2 = dq @ dq
        if math.sqrt(n2) < self.a["v_min_rad_s"]:
            return np.zeros(3)
        sb, eb, deb = (dq * ((x @ dq) / n2) for x in (s, e, de))
        return model.regressor(q, dq, eb * self.lam, deb * self.lam).T @ sb

    def step(self, model, t, q, dq, tau_ext, ddq_prev, remote):
        lam, k, beta, dt = self.lam, self.k, self.beta, self.dt
        if remote is not None:
            e, de = q - remote[0], dq - remote[1]
        else:
            e, de = np.zeros(2), np.zeros(2)
        s = dq + e * lam
        ybar = model.regressor(q, dq, e * lam, de * lam)
        coupling = (e * lam + de * beta) * k
        tau = -(ybar @ self.theta) - coupling - (model.D @ e) * lam
        tau = tau - dq * k

        pair = self.ident.observe(model, q, dq, tau_ext, ddq_prev, self.tau_prev)
        g = self.gradient(model, q, dq, tau_ext, ybar, s, e, de)
        inv_gamma = 1.0 / (self.gamma_a * np.exp(-self.gamma_f * t) + self.gamma_b)
        if pair is not None:
            y, yy = pair
            yty, ytau = y.T @ y, y.T @ yy
        else:
            yty, ytau = np.zeros((3, 3)), np.zeros(3)
        # Two joints, three parameters: Y^T Y has rank <= 2, lambda_min = 0 exactly.
        xi1 = self.a["alpha"] * np.linalg.norm(g) / (0.0 + self.a["delta"])
        xi = xi1 + self.a["xi2"]
        # Semi-implicit step of eq. (14): the linear part in theta-hat implicitly.
        A = np.eye(3) + np.diag(inv_gamma) @ (self.ident.P * xi + yty * xi1) * dt
        rhs = g + self.ident.R * xi + ytau * xi1
        b = self.theta + rhs * inv_gamma * dt
        th = np.linalg.solve(A, b)
        if np.all(np.isfinite(th)):
            self.theta = th
        self.tau_prev = tau
        return tau


# --------------------------------------------------------------------------- channel


class ConstantDelayChannel:
    """One direction: constant delay, fifo, nothing lost (channel/pipeline.rs, jitter = none)."""

    def __init__(self, delay_ns):
        self.delay_ns = delay_ns
        self.queue = deque()

    def push(self, now_ns, sample):
        self.queue.append((now_ns + self.delay_ns, sample))

    def poll(self, now_ns):
        out = []
        while self.queue and self.queue[0][0] <= now_ns:
            out.append(self.queue.popleft()[1])
        return out


# --------------------------------------------------------------------------- one side


class Side:
    """One arm, its controller, its remote sample and its log (side.rs Side)."""

    def __init__(self, scn, model, role, q0_deg, dq0_deg_s, remote_prior, steps):
        c = scn["controller"]
        self.model = model
        self.dt = scn["dt_s"]
        self.substeps = max(1, scn["substeps"])
        self.q, self.dq = deg2rad(q0_deg), deg2rad(dq0_deg_s)
        self.ctrl = Acgt(c, c["acgt"], c["theta0"], self.dt, role == "slave")
        self.remote = remote_prior  # (seq, t_s, q, dq) or None
        self.accepted = 0
        self.ddq_prev = None
        self.k = 0
        self.log = np.empty((steps, len(COLUMNS)))

    def sample(self):
        return (self.k, self.k * self.dt, self.q, self.dq)

    def receive(self, smp):
        seq, t_s, q, dq = smp
        if not (math.isfinite(t_s) and np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
            return
        r = self.remote
        if r is None or seq > r[0] or (self.accepted == 0 and seq == r[0]):
            self.remote = smp
            self.accepted += 1

    def step(self):
        t = self.k * self.dt
        q, dq, model = self.q, self.dq, self.model
        tau_ext = np.zeros(2)  # free motion: no hand, no wall
        force = np.zeros(2)
        remote = None if self.remote is None else (self.remote[2], self.remote[3])
        tau = self.ctrl.step(model, t, q, dq, tau_ext, self.ddq_prev, remote)
        ddq = model.forward_dynamics(q, dq, tau + tau_ext)
        th = self.ctrl.theta
        p = model.end_effector(q)
        if self.remote is not None:
            _, tr, qr, dqr = self.remote
        else:
            tr, qr, dqr = math.nan, np.full(2, math.nan), np.full(2, math.nan)
        self.log[self.k] = [
            t, q[0], q[1], dq[0], dq[1], ddq[0], ddq[1], tau[0], tau[1], tau_ext[0], tau_ext[1],
            tr, qr[0], qr[1], dqr[0], dqr[1], th[0], th[1], th[2], p[0], p[1], force[0], force[1],
            0.0,
        ]
        h = self.dt / self.substeps
        for _ in range(self.substeps):
            q, dq = rk4_step(model, q, dq, h, tau)
        self.q, self.dq = q, dq
        self.ddq_prev = ddq
        self.k += 1


# --------------------------------------------------------------------------- scenario


def load_scenario(path, regressor):
    with open(path, "rb") as f:
        raw = tomllib.load(f)
    scn = {
        "duration_s": raw["duration_s"],
        "dt_s": raw["dt_s"],
        "substeps": raw.get("substeps", 1),
        "before_first_sample": raw.get("before_first_sample", "hold"),
        "robot": {**ROBOT_DEFAULTS, **raw.get("robot", {})},
    }
    c = {**CONTROLLER_DEFAULTS, **{k: v for k, v in raw.get("controller", {}).items() if k != "acgt"}}
    c["acgt"] = {**ACGT_DEFAULTS, **raw.get("controller", {}).get("acgt", {})}
    if regressor is not None:
        c["regressor"] = regressor
    scn["controller"] = c
    problems = []
    if c["kind"] != "acgt":
        problems.append(f"controller.kind = {c['kind']!r} (only 'acgt')")
    if c["regressor"] not in ("ideal", "filtered"):
        problems.append(f"controller.regressor = {c['regressor']!r}")
    if scn["before_first_sample"] not in ("hold", "initial_state"):
        problems.append(f"before_first_sample = {scn['before_first_sample']!r}")
    for side in ("master", "slave"):
        s = raw.get(side, {})
        # An empty list means 0 for every joint (teleop's scenario reference).
        scn[side] = {k: s.get(k) or [0.0, 0.0] for k in ("q0_deg", "dq0_deg_s")}
    if raw.get("master", {}).get("operator", {}).get("enabled", False):
        problems.append("master.operator.enabled = true (free motion only)")
    if raw.get("slave", {}).get("wall", {}).get("enabled", False):
        problems.append("slave.wall.enabled = true (free motion only)")
    scn["delay_ns"] = {}
    for d in ("to_slave", "to_master"):
        ch = raw.get("channel", {}).get(d, {})
        if ch.get("jitter", {}).get("kind", "none") != "none":
            problems.append(f"channel.{d}.jitter.kind = {ch['jitter']['kind']!r} (only 'none')")
        if ch.get("loss", {}).get("kind", "none") != "none":
            problems.append(f"channel.{d}.loss.kind = {ch['loss']['kind']!r} (only 'none')")
        if ch.get("rate_hz", 0.0) != 0.0:
            problems.append(f"channel.{d}.rate_hz = {ch['rate_hz']} (only 0 = unlimited)")
        if "delay_trace" in ch:
            problems.append(f"channel.{d}.delay_trace is set (constant delay only)")
        delay_ms = float(ch.get("delay_ms", 0.0))
        if math.isfinite(delay_ms) and delay_ms >= 0.0:
            scn["delay_ns"][d] = round_half_away(delay_ms * 1e6)
        else:
            problems.append(f"channel.{d}.delay_ms = {delay_ms}")
    if problems:
        sys.exit("numpy_baseline: unsupported scenario " + str(path) + ":\n  " + "\n  ".join(problems))
    return scn


# --------------------------------------------------------------------------- run


def run(scn):
    steps = round_half_away(scn["duration_s"] / scn["dt_s"])
    dt_ns = round_half_away(scn["dt_s"] * 1e9)
    model = TwoLink(scn["robot"])  # both sides use the same arm

    def prior(of):
        if scn["before_first_sample"] != "initial_state":
            return None
        return (0, 0.0, deg2rad(scn[of]["q0_deg"]), deg2rad(scn[of]["dq0_deg_s"]))

    master = Side(scn, model, "master", scn["master"]["q0_deg"], scn["master"]["dq0_deg_s"],
                  prior("slave"), steps)
    slave = Side(scn, model, "slave", scn["slave"]["q0_deg"], scn["slave"]["dq0_deg_s"],
                 prior("master"), steps)
    to_slave = ConstantDelayChannel(scn["delay_ns"]["to_slave"])
    to_master = ConstantDelayChannel(scn["delay_ns"]["to_master"])
    for k in range(steps):
        now = k * dt_ns
        to_slave.push(now, master.sample())
        to_master.push(now, slave.sample())
        for smp in to_slave.poll(now):
            slave.receive(smp)
        for smp in to_master.poll(now):
            master.receive(smp)
        master.step()
        slave.step()
    return master, slave


def write_csv(path, log):
    with open(path, "w") as f:
        f.write(",".join(COLUMNS) + "\n")
        for row in log.tolist():
            f.write(",".join("NaN" if v != v else repr(v) for v in row) + "\n")


def main():
    here = Path(__file__).resolve().parent
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", type=Path, default=here.parent / "scenarios" / "paper-free.toml")
    ap.add_argument("--regressor", choices=["ideal", "filtered"], default=None,
                    help="override controller.regressor (default: the scenario's)")
    ap.add_argument("--out", type=Path, default=Path("runs/numpy-baseline"))
    ap.add_argument("--no-write", action="store_true", help="skip writing the CSV logs")
    args = ap.parse_args()

    scn = load_scenario(args.scenario, args.regressor)
    t0 = time.perf_counter()
    master, slave = run(scn)
    loop_s = time.perf_counter() - t0
    if not args.no_write:
        args.out.mkdir(parents=True, exist_ok=True)
        write_csv(args.out / "master.csv", master.log)
        write_csv(args.out / "slave.csv", slave.log)
    elapsed_s = time.perf_counter() - T_START
    print(f"regressor={scn['controller']['regressor']} steps={master.k}")
    print(f"loop_s={loop_s:.6f}")
    print(f"elapsed_s={elapsed_s:.6f}")


if __name__ == "__main__":
    main()
