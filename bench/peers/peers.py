"""Side-by-side benchmarks of tscal-core against OpenCV, NumPy and SciPy on the same inputs.

Run through bench/peers/run.sh (which makes the virtual environment, builds tscal and writes the
table into BENCHMARKS.md). Writes the inputs once into OUT, then measures in ROUNDS interleaved
rounds: each round runs the tscal example on them (its figures are medians of REPEATS runs inside
that process) and then times the peers in this process the same way (imports and process start
excluded). A row's ratio is the median of its per-round ratios, each pairing the two sides
measured within seconds of each other, so a drift of the machine's speed between the two sides
(this shared machine's throughput-bound timings swing by ±40 % over minutes) does not enter it.
Prints a Markdown table with the spread over the rounds on stdout, and writes the spreads inside
each tscal run into OUT/spreads.md.

Usage: peers.py OUT EXAMPLE [ROUNDS]   (ROUNDS default 15: in some rounds a neighbour on the
shared core slows tscal's vectorised loops by up to 2x and the interpreter-bound peers by far
less, so a row's median needs enough rounds not to land on those)
"""

import json
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

REPEATS = 15
ROUNDS = 15
CASES = {
    "paper": (2269.28, 2269.53, 628.28, 509.80, 0.045, -0.007),
    "strong": (2269.28, 2269.53, 628.28, 509.80, 0.3, -0.1),
}
FRAME_W, FRAME_H = 1280, 1024
SPOT = (640.37, 500.81, 1.4)  # true centre (u, v) and Gaussian sigma, px


def timed(fn, repeats=REPEATS):
    fn()
    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        runs.append(time.perf_counter() - start)
    runs.sort()
    return runs[0], runs[len(runs) // 2], runs[-1]


def project(intr, x, y):
    ax, ay, u0, v0, k1, k2 = intr
    r2 = x * x + y * y
    f = 1 + k1 * r2 + k2 * r2 * r2
    return u0 + ax * x * f, v0 + ay * y * f


def render(width, height, cu, cv, sigma, rng):
    """A pixel-integrated Gaussian spot on a background, with shot and read noise, 8-bit."""
    from math import erf, sqrt

    def cdf(edges, c):
        return np.array([0.5 * (1 + erf((e - c) / (sqrt(2) * sigma))) for e in edges])

    gx = np.diff(cdf(np.arange(width + 1) - 0.5, cu))
    gy = np.diff(cdf(np.arange(height + 1) - 0.5, cv))
    signal = 20.0 + 200.0 * 2 * np.pi * sigma * sigma * np.outer(gy, gx)  # peak ≈ 200 ADU
    noisy = rng.poisson(signal).astype(float) + rng.normal(0, 1.0, signal.shape)
    return np.clip(np.rint(noisy), 0, 254).astype(np.uint8)


def numpy_cog(img, threshold):
    w = np.maximum(img.astype(np.float64) - threshold, 0.0)
    total = w.sum()
    rows, cols = np.indices(img.shape)
    return (w * cols).sum() / total, (w * rows).sum() / total


def cv_moments_cog(img, threshold):
    w = np.maximum(img.astype(np.float32) - np.float32(threshold), 0)
    m = cv2.moments(w, binaryImage=False)
    return m["m10"] / m["m00"], m["m01"] / m["m00"]


def main():
    out = Path(sys.argv[1])
    example = sys.argv[2]
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(20261213)

    # Inputs, written once for both sides.
    us, vs = np.meshgrid(np.arange(FRAME_W + 1) - 0.5, np.arange(FRAME_H + 1) - 0.5)
    pixels = np.stack([us.ravel(), vs.ravel()], axis=1)
    pixels.astype("<f8").tofile(out / "pixels.f64")
    for case, intr in CASES.items():
        (out / f"intrinsics_{case}.txt").write_text(" ".join(repr(p) for p in intr))
    frame = render(FRAME_W, FRAME_H, *SPOT, rng)
    frame.tofile(out / "frame.u8")
    c0, r0 = int(round(SPOT[0])) - 32, int(round(SPOT[1])) - 32
    window = np.ascontiguousarray(frame[r0 : r0 + 64, c0 : c0 + 64])
    window.tofile(out / "window.u8")
    n_pairs = 20000
    truth = Rotation.random(n_pairs, random_state=7)
    r1 = rng.normal(size=(n_pairs, 3))
    r2 = rng.normal(size=(n_pairs, 3))
    r1 /= np.linalg.norm(r1, axis=1)[:, None]
    r2 /= np.linalg.norm(r2, axis=1)[:, None]
    b1 = truth.apply(r1) + rng.normal(scale=1e-4, size=(n_pairs, 3))
    b2 = truth.apply(r2) + rng.normal(scale=1e-4, size=(n_pairs, 3))
    b1 /= np.linalg.norm(b1, axis=1)[:, None]
    b2 /= np.linalg.norm(b2, axis=1)[:, None]
    w = np.stack([np.full(n_pairs, 0.28), np.full(n_pairs, 0.72)], axis=1)
    np.concatenate([b1, r1, b2, r2, w], axis=1).astype("<f8").tofile(out / "pairs.f64")

    rounds = int(sys.argv[3]) if len(sys.argv) > 3 else ROUNDS

    def run_tscal():
        lines = subprocess.run([example, str(out), str(REPEATS)], check=True, capture_output=True, text=True).stdout
        return {r["name"]: r for r in map(json.loads, lines.splitlines())}

    # Work that is timed: one entry per row, (work, tscal name, tscal figure of a tscal run,
    # peer name, peer timing in this process, quality). Figures are ns (or µs where the work
    # says so) per item.
    rows = []

    def row(work, tscal_name, tscal_fig, peer_name, peer_fig, quality):
        rows.append((work, tscal_name, tscal_fig, peer_name, peer_fig, quality))

    run_tscal()  # writes the outputs checked below

    # Distortion inversion.
    pts = pixels.reshape(-1, 1, 2)
    for case, intr in CASES.items():
        ax, ay, u0, v0, k1, k2 = intr
        k = np.array([[ax, 0, u0], [0, ay, v0], [0, 0, 1]], dtype=np.float64)
        dist = np.array([k1, k2, 0, 0, 0], dtype=np.float64)
        beams = np.fromfile(out / f"beams_{case}.f64", dtype="<f8").reshape(-1, 2)
        ok = np.isfinite(beams[:, 0])
        bu, bv = project(intr, beams[ok, 0], beams[ok, 1])
        ours_err = np.max(np.hypot(bu - pixels[ok, 0], bv - pixels[ok, 1]))
        refused = int((~ok).sum())
        # `k` and `dist` bound as default arguments: the rounds call these after the loop has moved on.
        for label, fn in [
            ("cv2.undistortPoints (default: 5 iterations)", lambda k=k, dist=dist: cv2.undistortPoints(pts, k, dist)),
            (
                "cv2.undistortPoints (tight: 100 it, eps 1e-12 px)",
                lambda k=k, dist=dist: cv2.undistortPoints(
                    pts, k, dist, None, None, None, (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
                ),
            ),
        ]:
            und = fn().reshape(-1, 2)
            pu, pv = project(intr, und[:, 0], und[:, 1])
            err = np.hypot(pu - pixels[:, 0], pv - pixels[:, 1])
            peer_err = np.nanmax(np.where(ok, err, np.nan))
            quality = (
                f"max round trip: tscal {ours_err:.1e} px, peer {peer_err:.1e} px"
                + (f"; tscal refused {refused} px outside the invertible radius" if refused else "")
            )
            row(f"unproject, {case} (k1={k1}, k2={k2})", "unproject",
                lambda o, case=case: o[f"unproject_{case}"]["ns_per_item_median"],
                label, lambda fn=fn: timed(fn)[1] / len(pixels) * 1e9, quality)

    # Centroid.
    centroids = np.fromfile(out / "centroids.f64", dtype="<f8").reshape(-1, 2)
    threshold = 20.0 + 3 * np.sqrt(20.0 + 1.0)
    for i, (name, img, origin) in enumerate([("frame", frame, (0, 0)), ("window", window, (c0, r0))]):
        ours_err = np.hypot(centroids[i, 0] + origin[0] - SPOT[0], centroids[i, 1] + origin[1] - SPOT[1])
        for label, fn in [("cv2.moments (thresholded)", cv_moments_cog), ("NumPy centre of gravity", numpy_cog)]:
            cu, cv = fn(img, threshold)
            peer_err = np.hypot(cu + origin[0] - SPOT[0], cv + origin[1] - SPOT[1])
            quality = f"error vs truth: tscal {ours_err:.3f} px, peer {peer_err:.3f} px"
            row(f"centroid, {name} {img.shape[1]}x{img.shape[0]} (us)", "find_spot",
                lambda o, name=name: o[f"centroid_{name}"]["ns_per_item_median"] / 1e3,
                label, lambda fn=fn, img=img: timed(lambda: fn(img, threshold), REPEATS * 2)[1] * 1e6, quality)

    # Two-vector attitude.
    rot = np.fromfile(out / "rotations.f64", dtype="<f8").reshape(-1, 3, 3)
    n_check = 2000

    def scipy_all():
        return [Rotation.align_vectors(np.stack([b1[i], b2[i]]), np.stack([r1[i], r2[i]]), weights=w[i])[0]
                for i in range(n_check)]

    peer = scipy_all()
    disagreement = max(
        (Rotation.from_matrix(rot[i]) * peer[i].inv()).magnitude() for i in range(n_check)
    )
    scipy_ns = lambda: timed(scipy_all, 5)[1] / n_check * 1e9
    for name in ["wahba_closed_form", "wahba_svd"]:
        row("two-vector attitude (ns)", name.replace("wahba_", ""), lambda o, name=name: o[name]["ns_per_item_median"],
            "scipy Rotation.align_vectors (loop)", scipy_ns, f"max disagreement with scipy {disagreement:.1e} rad")

    # The rounds: tscal, then every peer, `rounds` times. A peer timed by several rows (scipy)
    # is timed once a round.
    ours_rounds, peer_rounds = [], []
    for _ in range(rounds):
        o = run_tscal()
        ours_rounds.append(o)
        cache = {}
        for r in rows:
            if id(r[4]) not in cache:
                cache[id(r[4])] = r[4]()
        peer_rounds.append([cache[id(r[4])] for r in rows])

    def spread(values):
        values = sorted(values)
        return values[len(values) // 2], values[0], values[-1]

    print(f"{rounds} interleaved rounds; each figure is the median over the rounds of a median of {REPEATS}"
          f" runs (the centroid's {REPEATS * 4} runs, the peers' {REPEATS * 2}), [min–max over the rounds].")
    print()
    print("| work | tscal | tscal (median) | peer | peer (median) | peer/tscal | 5x target | accuracy |")
    print("|---|---|---|---|---|---|---|---|")
    for k, (work, tscal_name, tscal_fig, peer_name, _, quality) in enumerate(rows):
        t = [tscal_fig(o) for o in ours_rounds]
        p = [pr[k] for pr in peer_rounds]
        ratio = spread([b / a for a, b in zip(t, p)])
        tm, pm = spread(t), spread(p)
        verdict = "met" if ratio[0] >= 5.0 else "MISSED (target 5x)"
        print(f"| {work} | {tscal_name} | {tm[0]:.1f} [{tm[1]:.1f}–{tm[2]:.1f}] | {peer_name} | "
              f"{pm[0]:.1f} [{pm[1]:.1f}–{pm[2]:.1f}] | {ratio[0]:.1f}x [{ratio[1]:.1f}–{ratio[2]:.1f}] | "
              f"{verdict} | {quality} |")
    print()
    print("Memory bandwidth of the centroid (it reads the frame once; a copy reads and writes it, in the"
          " same tscal run), target 0.5:")
    for name in ["frame", "window"]:
        fractions = spread([o[f"copy_{name}"]["ns_per_item_median"] / (2 * o[f"centroid_{name}"]["ns_per_item_median"])
                            for o in ours_rounds])
        verdict = ("met" if fractions[0] >= 0.5 else "MISSED") if name == "frame" else \
            "a 4 KiB window stays in L1: no bandwidth bound, shown for completeness"
        print(f"- {name}: {fractions[0]:.2f} [{fractions[1]:.2f}–{fractions[2]:.2f}] of copy bandwidth ({verdict})")
    # The per-round spreads are for the reader of this run, not for BENCHMARKS.md.
    spreads = out / "spreads.md"
    with spreads.open("w") as f:
        print("Spreads inside the tscal runs (wall ns per item min/median/max, each round):", file=f)
        for name in ours_rounds[0]:
            cells = "; ".join(f"{o[name]['ns_per_item_min']:.1f} / {o[name]['ns_per_item_median']:.1f} /"
                              f" {o[name]['ns_per_item_max']:.1f}" for o in ours_rounds)
            print(f"- {name}: {cells}", file=f)
    print(f"Spreads inside the tscal runs, per round: {spreads}", file=sys.stderr)


if __name__ == "__main__":
    main()
