#!/usr/bin/env python3
"""The imaging calibration of Gao 2017 (Eqs. 11-14) with scipy.optimize.least_squares, method="lm"
(MINPACK) and method="trf", on the identical model, data and start as `tscal` (read from the
problem file that `tscal calibrate sensor --write-problem` writes), plus the inclinometer
Procrustes (Eqs. 15-20) and the covariance s^2 (J^T J)^-1: the same work as the `calibration`
criterion bench.

Usage: calibration_vs_scipy.py PROBLEM.json RUST_ESTIMATES.json [--repeat N]
Prints a Markdown table, one row per method: the tool's time (criterion's median and its 95 %
confidence interval), scipy's (median and quartiles of N runs, excluding import and process
start), the ratio against the 5x target, the final cost's difference from the tool's (must be
within 1e-9 relative) and how far the solutions differ.
"""
import json
import sys
import time

import numpy as np
import scipy
from scipy.optimize import least_squares


def rodrigues(w):
    theta = np.linalg.norm(w)
    k = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if theta < 1e-300:
        return np.eye(3) + k
    return np.eye(3) + np.sin(theta) / theta * k + (1 - np.cos(theta)) / theta**2 * (k @ k)


def load(path):
    with open(path) as f:
        p = json.load(f)
    assert p["format"] == "tscal-imaging-problem" and p["version"] == 1
    pts = p["points"]
    r_from_base = np.array([q["r_from_base"] for q in pts])  # n x 3 x 3
    delta = np.array([q["delta_hz_rad"] for q in pts])
    elev = np.array([q["elevation_rad"] for q in pts])
    uv = np.array([[q["u_px"], q["v_px"]] for q in pts])
    return p, r_from_base, delta, elev, uv


def make_residual(c0, r_from_base, delta, elev, uv):
    measured = uv.ravel()

    def residual(x):
        phi, w, (ax, ay, u0, v0, k1, k2) = x[0], x[1:4], x[4:10]
        c_from_r = rodrigues(w) @ c0  # left update, as tscal's retraction
        az = phi + delta
        base_v = np.stack([np.cos(az) * np.cos(elev), np.sin(az) * np.cos(elev), np.sin(elev)], axis=1)
        beam = np.einsum("ij,njk,nk->ni", c_from_r, r_from_base, base_v)
        x_, y_ = beam[:, 0] / beam[:, 2], beam[:, 1] / beam[:, 2]
        r2 = x_ * x_ + y_ * y_
        f = 1 + k1 * r2 + k2 * r2 * r2
        model = np.stack([u0 + ax * x_ * f, v0 + ay * y_ * f], axis=1).ravel()
        return measured - model

    return residual


METHODS = ("lm", "trf")


def calibrate(problem, r_from_base, delta, elev, uv, method):
    start = problem["start"]
    c0 = np.array(start["c_from_r"])
    x0 = np.concatenate([[start["phi_rad"]], np.zeros(3), start["intrinsics"]])
    res = least_squares(make_residual(c0, r_from_base, delta, elev, uv), x0, method=method,
                        xtol=1e-10, ftol=1e-10, gtol=1e-10)
    m, n = res.jac.shape
    s2 = 2 * res.cost / (m - n)
    cov = s2 * np.linalg.inv(res.jac.T @ res.jac)
    # Inclinometer: i_from_r by Procrustes with the determinant guard.
    a = np.array([t["up_in_r"] for t in problem["inclinometer"]])
    d = np.array([t["up_in_incl"] for t in problem["inclinometer"]])
    u, _, vt = np.linalg.svd(d.T @ a)
    i_from_r = u @ np.diag([1, 1, np.linalg.det(u) * np.linalg.det(vt)]) @ vt
    c_from_r = rodrigues(res.x[1:4]) @ c0
    c_from_i = c_from_r @ i_from_r.T
    return res, np.sqrt(np.diag(cov)), c_from_r, c_from_i


def main():
    args = sys.argv[1:]
    repeat = 20
    if "--repeat" in args:
        i = args.index("--repeat")
        repeat = int(args[i + 1])
        del args[i:i + 2]
    problem_path, estimates_path = args
    problem, r_from_base, delta, elev, uv = load(problem_path)
    sol = problem["solution"]
    tool_cost = problem["solution_cost_px2"]
    with open(estimates_path) as f:
        estimates = json.load(f)
    median = estimates["median"]
    rust_s = median["point_estimate"] * 1e-9
    rust_lo = median["confidence_interval"]["lower_bound"] * 1e-9
    rust_hi = median["confidence_interval"]["upper_bound"] * 1e-9
    print(f"scipy {scipy.__version__}, numpy {np.__version__}: least_squares (forward-difference "
          f"Jacobian, xtol = ftol = gtol = 1e-10) + Procrustes + covariance on {len(uv)} + "
          f"{len(problem['inclinometer'])} positions; scipy times over {repeat} runs.")
    print()
    print("| work | tscal | tscal (median) | peer | peer (median) | peer/tscal | 5x target | accuracy |")
    print("|---|---|---|---|---|---|---|---|")
    for method in METHODS:
        res, sigma, c_from_r, _ = calibrate(problem, r_from_base, delta, elev, uv, method)
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            calibrate(problem, r_from_base, delta, elev, uv, method)
            times.append(time.perf_counter() - t0)
        t = np.array(times) * 1e3
        q1, med, q3 = np.percentile(t, [25, 50, 75])
        rel_cost = (res.cost - tool_cost) / tool_cost
        d_intr = np.max(np.abs(res.x[4:10] - np.array(sol["intrinsics"])) / np.maximum(np.abs(sol["intrinsics"]), 1e-2))
        d_rot = np.linalg.norm(c_from_r - np.array(sol["c_from_r"]))
        d_phi = abs(res.x[0] - sol["phi_rad"])
        d_sigma = np.max(np.abs(sigma - np.array(problem["solution_sigma"])) / np.array(problem["solution_sigma"]))
        cost_verdict = "met" if abs(rel_cost) <= 1e-9 else "MISSED"
        ratio = med * 1e-3 / rust_s
        verdict = "met" if ratio >= 5.0 else "MISSED (target 5x)"
        print(f"| sensor calibration, {len(uv)} + {len(problem['inclinometer'])} positions (ms) | "
              f"library call (criterion) | {rust_s * 1e3:.3f} (95 % CI {rust_lo * 1e3:.3f}–{rust_hi * 1e3:.3f}) | "
              f"scipy least_squares {method} | {med:.3f} (quartiles {q1:.3f}–{q3:.3f}) | {ratio:.1f}x | "
              f"{verdict} | final cost {rel_cost:+.2e} relative (≤ 1e-9: {cost_verdict}; status {res.status}, "
              f"{res.nfev} evaluations); solutions differ by ≤ {d_intr:.1e} relative in the intrinsics, "
              f"{d_rot:.1e} in c_from_r, {d_phi:.1e} rad in φ, {d_sigma:.1e} relative in σ |")


if __name__ == "__main__":
    main()
