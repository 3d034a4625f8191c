#!/usr/bin/env python3
"""The N-theodolite bundle adjustment of Wu 2016 (Sec. IV, Eqs. 10-14) with
scipy.optimize.least_squares on the identical residuals, data and start as `tscal` (read from
the problem file that `tscal ntheo calibrate --write-problem` writes; its header documents the
residuals), method "lm" (MINPACK) and "trf", each with the analytic Jacobian, plus the
covariance (J^T J)^-1: the same work as the `ntheo_bundle/adjust` criterion bench.

Usage: ntheo_vs_scipy.py PROBLEM.json CRITERION_DIR [--repeat N]
  CRITERION_DIR: target/criterion/ntheo_bundle/adjust/new (its sample.json).
Prints a Markdown table, one row per method: each side's median time and its spread (min-max)
over the runs, the ratio against the 5x target, the final cost's relative difference from the
tool's (must be <= 1e-9) and the largest differences of the solutions.
"""
import argparse
import json
import os
import time

import numpy as np
import scipy
from scipy.optimize import least_squares


def skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def exp_so3(w):
    theta = np.linalg.norm(w)
    k = skew(w)
    if theta < 1e-12:
        return np.eye(3) + k
    return np.eye(3) + np.sin(theta) / theta * k + (1 - np.cos(theta)) / theta**2 * (k @ k)


def left_jacobian(w):
    """J_l(w): Exp(w + d) = Exp(J_l(w) d) Exp(w) to first order."""
    theta = np.linalg.norm(w)
    k = skew(w)
    if theta < 1e-8:
        return np.eye(3) + 0.5 * k
    return (np.eye(3) + (1 - np.cos(theta)) / theta**2 * k
            + (theta - np.sin(theta)) / theta**3 * (k @ k))


class Bundle:
    """x = [w_1, T_1, w_2, T_2, ..., X_0, X_1, ...]; R_s = Exp(w_s) R0_s (tscal's left update)."""

    def __init__(self, problem):
        assert problem["format"] == "tscal-ntheo-bundle-problem" and problem["version"] == 1
        self.s = problem["station_count"]
        aims = problem["aims"]
        self.tgt = np.array([a["target"] for a in aims])
        self.st = np.array([a["station"] for a in aims])
        self.p = np.array([a["point_mm"] for a in aims])
        self.b = np.einsum("kij,klj->kil", np.array([a["whiten"] for a in aims]),
                           np.array([a["across"] for a in aims]))  # whiten @ across^T, k x 2 x 3
        bars = problem["bars"]
        self.ends = np.array([b["ends"] for b in bars]).reshape(-1, 2)
        self.length = np.array([b["length_mm"] for b in bars])
        self.sigma = np.array([b["sigma_mm"] for b in bars])
        start = problem["start"]
        self.r0 = np.array([p["rotation_first_from_station"] for p in start["poses"]])
        t0 = np.array([p["translation_mm"] for p in start["poses"]])
        self.targets = len(start["points_mm"])
        self.x0 = np.concatenate([np.concatenate([np.zeros((self.s - 1, 3)), t0], axis=1).ravel(),
                                  np.array(start["points_mm"]).ravel()])
        self.pose_dim = 6 * (self.s - 1)
        self.m = 2 * len(aims) + len(bars)

    def unpack(self, x):
        poses = x[:self.pose_dim].reshape(-1, 6)
        w = poses[:, :3]
        rot = np.concatenate([np.eye(3)[None], np.array([exp_so3(wi) @ r for wi, r in zip(w, self.r0)])])
        trans = np.concatenate([np.zeros((1, 3)), poses[:, 3:]])
        points = x[self.pose_dim:].reshape(-1, 3)
        return w, rot, trans, points

    def residual(self, x):
        _, rot, trans, points = self.unpack(x)
        d = points[self.tgt] - trans[self.st]
        x_in_station = np.einsum("kji,kj->ki", rot[self.st], d)
        r_aims = np.einsum("kij,kj->ki", self.b, x_in_station - self.p).ravel()
        diff = points[self.ends[:, 0]] - points[self.ends[:, 1]]
        r_bars = (np.linalg.norm(diff, axis=1) - self.length) / self.sigma
        return np.concatenate([r_aims, r_bars])

    def jacobian(self, x):
        w, rot, trans, points = self.unpack(x)
        k = len(self.tgt)
        jac = np.zeros((self.m, len(x)))
        m_point = np.einsum("kij,klj->kil", self.b, rot[self.st])  # B R^T, k x 2 x 3
        two, three = np.arange(2)[None, :, None], np.arange(3)[None, None, :]
        rows = (2 * np.arange(k))[:, None, None] + two
        point_cols = (self.pose_dim + 3 * self.tgt)[:, None, None] + three
        jac[rows, point_cols] = m_point
        seen = np.nonzero(self.st > 0)[0]
        d = points[self.tgt[seen]] - trans[self.st[seen]]
        skew_d = np.zeros((len(seen), 3, 3))
        skew_d[:, 0, 1], skew_d[:, 0, 2], skew_d[:, 1, 2] = -d[:, 2], d[:, 1], -d[:, 0]
        skew_d -= skew_d.transpose(0, 2, 1)
        jl = np.array([left_jacobian(wi) for wi in w])[self.st[seen] - 1]
        pose_cols = (6 * (self.st[seen] - 1))[:, None, None] + three
        jac[rows[seen], pose_cols] = np.einsum("aij,ajk,akl->ail", m_point[seen], skew_d, jl)
        jac[rows[seen], pose_cols + 3] = -m_point[seen]
        diff = points[self.ends[:, 0]] - points[self.ends[:, 1]]
        u = diff / (np.linalg.norm(diff, axis=1) * self.sigma)[:, None]
        bar_rows = (2 * k + np.arange(len(self.length)))[:, None]
        jac[bar_rows, (self.pose_dim + 3 * self.ends[:, :1]) + np.arange(3)] = u
        jac[bar_rows, (self.pose_dim + 3 * self.ends[:, 1:]) + np.arange(3)] = -u
        return jac

    def solve(self, method):
        res = least_squares(self.residual, self.x0, jac=self.jacobian, method=method,
                            xtol=1e-10, ftol=1e-10, gtol=1e-10)
        cov = np.linalg.inv(res.jac.T @ res.jac)
        return res, cov


def spread(times_s):
    t = np.sort(np.asarray(times_s)) * 1e3
    return float(np.median(t)), float(t[0]), float(t[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("problem", help="tscal-ntheo-bundle-problem JSON")
    parser.add_argument("criterion_dir", help="criterion's output of ntheo_bundle/adjust (new/)")
    parser.add_argument("--repeat", type=int, default=30, help="timed scipy runs per method")
    args = parser.parse_args()
    repeat, criterion_dir = args.repeat, args.criterion_dir
    with open(args.problem) as f:
        problem = json.load(f)
    bundle = Bundle(problem)
    # The analytic Jacobian against central differences, so the peer solves the same problem.
    x = bundle.x0
    h = 1e-6
    numeric = np.stack([(bundle.residual(x + h * e) - bundle.residual(x - h * e)) / (2 * h)
                        for e in np.eye(len(x))], axis=1)
    jac_error = np.max(np.abs(numeric - bundle.jacobian(x))) / np.max(np.abs(numeric))

    with open(os.path.join(criterion_dir, "sample.json")) as f:
        sample = json.load(f)
    per_iter = np.array(sample["times"]) / np.array(sample["iters"]) * 1e-9
    rust_med, rust_lo, rust_hi = spread(per_iter)
    tool_cost = problem["solution_cost"]
    print(f"scipy {scipy.__version__}, numpy {np.__version__}: {len(bundle.tgt)} aims, {len(bundle.length)} "
          f"bars, {len(bundle.x0)} parameters (analytic Jacobian, max relative error vs central "
          f"differences {jac_error:.1e}), covariance included; tscal over {len(per_iter)} criterion "
          f"samples ({problem['solution_iterations']} iterations), scipy over {repeat} runs.")
    print()
    print("| work | tscal | tscal (median) | peer | peer (median) | peer/tscal | 5x target | accuracy |")
    print("|---|---|---|---|---|---|---|---|")
    for method in ["lm", "trf"]:
        res, _ = bundle.solve(method)
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            bundle.solve(method)
            times.append(time.perf_counter() - t0)
        med, lo, hi = spread(times)
        rel = abs(res.cost - tool_cost) / tool_cost
        _, rot, trans, points = bundle.unpack(res.x)
        sol = problem["solution"]
        d_t = np.max(np.abs(trans[1:] - np.array([p["translation_mm"] for p in sol["poses"]])))
        d_x = np.max(np.abs(points - np.array(sol["points_mm"])))
        cost_verdict = "met" if rel <= 1e-9 else "MISSED"
        ratio = med / rust_med
        verdict = "met" if ratio >= 5.0 else "MISSED (target 5x)"
        print(f"| N-theodolite bundle, {len(bundle.tgt)} aims + {len(bundle.length)} bars (ms) | "
              f"`adjust` (criterion) | {rust_med:.3f} (min {rust_lo:.3f}, max {rust_hi:.3f}) | "
              f"scipy least_squares {method} | {med:.3f} (min {lo:.3f}, max {hi:.3f}) | {ratio:.1f}x | "
              f"{verdict} | final cost {rel:.1e} relative (≤ 1e-9: {cost_verdict}; status {res.status}, "
              f"{res.nfev} evaluations), max dT {d_t:.1e} mm, max dX {d_x:.1e} mm |")


if __name__ == "__main__":
    main()
