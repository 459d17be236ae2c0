#!/usr/bin/env python3
"""Recomputes teleop_common::robot's results with Pinocchio and prints the errors.

Input: the JSON written by the Rust test `robot_pinocchio` under TELEOP_PIN_DUMP
(deploy/robots/README.md has the commands). For each case, the URDF is loaded with
pinocchio.buildModelFromUrdf (the whole tree, fixed base at the URDF root), the joints the
chain locked are locked at pinocchio.neutral (position 0, like the chain) with
buildReducedModel, and every state is recomputed.

Relative error of a quantity x (a vector or matrix per state s):
    max_s ||x_rust(s) - x_pin(s)||_max / max(||x_pin(s)||_max, 1e-6 * max_s' ||x_pin(s')||_max)
i.e. per-state relative in the max norm, with a floor at a millionth of the quantity's
largest size over the data set (so a state where x is nearly zero does not divide by ~0).
Exits non-zero if any error exceeds --tol (default 1e-9).
"""

import argparse
import json
import sys

import numpy as np
import pinocchio as pin

# Ours: [m, mc, Ixx, Ixy, Ixz, Iyy, Iyz, Izz]; Pinocchio's: [m, mc, Ixx, Ixy, Iyy, Ixz, Iyz, Izz].
PERM = [0, 1, 2, 3, 4, 5, 7, 6, 8, 9]


def reorder_params(x, n):
    """Columns (or entries) of ours in Pinocchio's order, per body (the map is an involution)."""
    idx = [10 * b + PERM[k] for b in range(n) for k in range(10)]
    return x[..., idx]


def rel_error(rust, pins):
    rust, pins = np.asarray(rust), np.asarray(pins)
    axes = tuple(range(1, pins.ndim))
    size = np.abs(pins).max(axis=axes) if axes else np.abs(pins)
    err = np.abs(rust - pins).max(axis=axes) if axes else np.abs(rust - pins)
    floor = 1e-6 * size.max() if size.max() > 0 else 1e-300
    return float((err / np.maximum(size, floor)).max()), float(err.max()), float(size.max())


def pin_q(model, q):
    """Our joint positions as Pinocchio's configuration (continuous joints are cos, sin)."""
    out = np.zeros(model.nq)
    for k, j in enumerate(model.joints[1:]):
        if j.nq == 2:
            out[j.idx_q : j.idx_q + 2] = [np.cos(q[k]), np.sin(q[k])]
        else:
            out[j.idx_q] = q[k]
    return out


def check(case, tol):
    full = pin.buildModelFromUrdf(case["urdf"])
    locked = [full.getJointId(name) for name in case["locked"]]
    model = pin.buildReducedModel(full, locked, pin.neutral(full)) if locked else full
    names = list(model.names)[1:]
    if names != case["joints"]:
        sys.exit(f"{case['name']}: Pinocchio's joints {names} are not {case['joints']}")
    model.gravity.linear = np.array(case["gravity"])
    data = model.createData()
    n = model.nv
    fid = model.getFrameId(case["tip"])
    theta_pin = np.concatenate(
        [model.inertias[i].toDynamicParameters() for i in range(1, n + 1)]
    )
    damping = np.array(model.damping)
    print(
        f"\n{case['name']}: {n} joints {names}, base {case['base']}, tip {case['tip']}, "
        f"locked {case['locked']}, gravity {case['gravity']}, {len(case['states'])} states"
    )
    print(f"  Pinocchio armature {list(model.armature)} (0 expected: the chain has none)")

    got = {k: [] for k in [
        "theta (vs toDynamicParameters, reordered)", "damping (vs model.damping)",
        "M (crba)", "C (computeCoriolisMatrix)", "C qdot (nonLinearEffects - g)",
        "g (computeGeneralizedGravity)", "tau = ID (rnea)",
        "Y (computeJointTorqueRegressor, reordered)", "Y theta (vs rnea)",
        "Y_b theta_b (vs rnea)", "Y(q,qd,v,a) theta (vs M a + C v + g)",
        "Y_p theta (vs M v)", "Y_c theta (vs C^T v)", "Y_g theta (vs g)",
        "forward dynamics (vs aba with tau - D qdot)", "tip position (oMf)",
        "tip rotation (oMf)", "tip Jacobian (LOCAL_WORLD_ALIGNED)",
    ]}
    pin_pairs = {k: [] for k in got}
    stacked = []
    for s in case["states"]:
        q = pin_q(model, np.array(s["q"]))
        dq, ddq = np.array(s["dq"]), np.array(s["ddq"])
        v, a = np.array(s["v"]), np.array(s["a"])
        M = pin.crba(model, data, q).copy()
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(model, data, q, dq).copy()
        g = pin.computeGeneralizedGravity(model, data, q).copy()
        nle = pin.nonLinearEffects(model, data, q, dq).copy()
        tau = pin.rnea(model, data, q, dq, ddq).copy()
        Y = pin.computeJointTorqueRegressor(model, data, q, dq, ddq).copy()
        stacked.append(Y)
        fd = pin.aba(model, data, q, dq, np.array(s["tau_in"]) - damping * dq).copy()
        pin.framesForwardKinematics(model, data, q)
        oMf = data.oMf[fid]
        J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        pairs = [
            (np.array(case["theta"]), theta_pin, True),
            (np.array(case["damping"]), damping, False),
            (s["m"], M, False),
            (s["c"], C, False),
            (s["cdq"], nle - g, False),
            (s["g"], g, False),
            (s["tau"], tau, False),
            (np.array(s["y"]), Y, True),
            (s["y_theta"], tau, False),
            (s["yb_thetab"], tau, False),
            (s["ysl_theta"], M @ a + C @ v + g, False),
            (s["yp_theta"], M @ v, False),
            (s["yc_theta"], C.T @ v, False),
            (s["yg_theta"], g, False),
            (s["fd"], fd, False),
            (s["tip_pos"], oMf.translation.copy(), False),
            (s["tip_rot"], oMf.rotation.copy(), False),
            (s["jac"], J.copy(), False),
        ]
        for key, (r, p, reorder) in zip(got, pairs):
            r = np.asarray(r, dtype=float)
            got[key].append(reorder_params(r, n) if reorder else r)
            # A copy: Pinocchio's results are views of `data`, rewritten at the next state.
            pin_pairs[key].append(np.array(p, dtype=float))
    worst = 0.0
    print(f"  {'quantity':46} {'max rel err':>12} {'max abs err':>12} {'max |x_pin|':>12}")
    for key in got:
        rel, ab, size = rel_error(np.array(got[key]), np.array(pin_pairs[key]))
        worst = max(worst, rel)
        flag = "" if rel <= tol else "  <-- above tolerance"
        print(f"  {key:46} {rel:12.3e} {ab:12.3e} {size:12.3e}{flag}")
    # The number of base parameters, independently: the rank of Pinocchio's stacked regressor.
    sv = np.linalg.svd(np.vstack(stacked), compute_uv=False)
    rank = int((sv > 1e-8 * sv[0]).sum())
    print(
        f"  base parameters: ours {case['base_rank']}, rank of Pinocchio's stacked regressor "
        f"(SVD, sigma > 1e-8 sigma_max) {rank}"
    )
    return worst <= tol and rank == case["base_rank"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dump", help="the JSON written under TELEOP_PIN_DUMP")
    ap.add_argument("--tol", type=float, default=1e-9, help="largest relative error accepted")
    args = ap.parse_args()
    with open(args.dump) as f:
        cases = json.load(f)["cases"]
    print(f"Pinocchio {pin.__version__}, numpy {np.__version__}")
    ok = all([check(c, args.tol) for c in cases])
    print("\nall within tolerance" if ok else "\nSOME ERRORS ABOVE TOLERANCE")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
