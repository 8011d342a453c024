#!/usr/bin/env python3
"""Times python-control/scipy on the example-1 FTSHI feasible-region grid.

The same computation as `cargo bench -p orchard-controls --bench region`: for each
(p, delta) point of the 1000 x 1000 grid (p in [0.001, 1], delta in [0.05, 2.5] s),
the exact DT system of the FTSHI-driven plant (scipy.linalg.expm of the augmented
matrix, then the off-phase exponential: the crate's reference method), then
python-control's `StateSpace.zeros()` and the |z| < 1 test. A point-by-point loop over
the full grid would take hours, so a random subsample is timed and the per-point
time is extrapolated to 1,000,000 points.

It also recomputes, independently of the Rust code, three thesis values
(section 2.2.1) by bisection, as a cross-check.

Usage: python_region.py [--points N] [--seed S]   (prints one JSON object)
"""

import argparse
import json
import platform
import time

import control
import numpy as np
import scipy
import scipy.linalg

EX1_NUM = np.polymul([1.0, -5.0], [1.0, 0.0, 1.0])
EX1_DEN = np.polymul(np.polymul([1.0, 2.0], [1.0, 1.0]), [1.0, 2.0, 5.0])
MARGIN = 1e-9


def plant():
    sys = control.tf2ss(control.tf(EX1_NUM, EX1_DEN))
    return np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C), np.asarray(sys.D)


def dt_system(a, b, hold, delta, p):
    """Exact DT (Ad, Bd) of the hold-driven plant, unit-height holds."""
    n = a.shape[0]
    if hold == "zoshi":
        p = 1.0
    t_on = p * delta
    m = np.zeros((n + 2, n + 2))
    m[:n, :n] = a
    m[:n, n:n + 1] = b
    m[n, n + 1] = 1.0
    e = scipy.linalg.expm(m * t_on)
    phi1, phi2 = e[:n, n:n + 1], e[:n, n + 1:n + 2]
    c0, c1 = {"zoshi": (1.0, 0.0), "spshi": (1.0, 0.0), "ftshi": (1.0, -1.0), "btshi": (0.0, 1.0)}[hold]
    bd = c0 * phi1 + c1 * phi2 / t_on
    ad = e[:n, :n]
    if delta > t_on:
        e_off = scipy.linalg.expm(a * (delta - t_on))
        bd, ad = e_off @ bd, e_off @ ad
    return ad, bd


def feasible(sysm, hold, delta, p):
    a, b, c, d = sysm
    ad, bd = dt_system(a, b, hold, delta, p)
    z = control.ss(ad, bd, c, d, delta).zeros()
    return bool(np.all(np.abs(z) < 1.0 - MARGIN))


def bisect(f, bad, good, tol=1e-4):
    while abs(good - bad) > tol:
        mid = 0.5 * (good + bad)
        if f(mid):
            good = mid
        else:
            bad = mid
    return good


def smallest_period(sysm, hold, p, lo=0.05, hi=3.0, n=600):
    grid = np.linspace(lo, hi, n)
    for j, d in enumerate(grid):
        if feasible(sysm, hold, d, p):
            return float(d) if j == 0 else bisect(lambda x: feasible(sysm, hold, x, p), grid[j - 1], d)
    return None


def largest_duty(sysm, hold, delta, lo=0.01, hi=1.0, n=100):
    grid = np.linspace(lo, hi, n)
    for j in range(n - 1, -1, -1):
        if feasible(sysm, hold, delta, grid[j]):
            return float(grid[j]) if j == n - 1 else bisect(lambda x: feasible(sysm, hold, delta, x), grid[j + 1], grid[j])
    return None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-check", action="store_true", help="skip the thesis cross-check values")
    args = ap.parse_args()
    sysm = plant()
    duties = np.linspace(0.001, 1.0, 1000)
    periods = np.linspace(0.05, 2.5, 1000)
    rng = np.random.default_rng(args.seed)
    idx = rng.integers(0, 1000, size=(args.points, 2))
    t0 = time.perf_counter()
    count = 0
    for i, j in idx:
        count += feasible(sysm, "ftshi", periods[j], duties[i])
    elapsed = time.perf_counter() - t0
    per_point = elapsed / args.points
    out = {
        "points_timed": args.points,
        "feasible_fraction": count / args.points,
        "seconds": elapsed,
        "us_per_point": per_point * 1e6,
        "extrapolated_seconds_1e6_points": per_point * 1e6,
        "python": platform.python_version(),
        "control": control.__version__,
        "scipy": scipy.__version__,
        "numpy": np.__version__,
    }
    if not args.no_check:
        out["check"] = {
            "ex1_spshi_p0.8_smallest_period": smallest_period(sysm, "spshi", 0.8),
            "ex1_ftshi_p0.8_smallest_period": smallest_period(sysm, "ftshi", 0.8),
            "ex1_btshi_p0.8_smallest_period": smallest_period(sysm, "btshi", 0.8),
            "ex1_ftshi_delta0.3_largest_duty": largest_duty(sysm, "ftshi", 0.3),
            "ex1_spshi_delta0.3_largest_duty": largest_duty(sysm, "spshi", 0.3),
            "ex1_btshi_delta0.3_largest_duty": largest_duty(sysm, "btshi", 0.3),
        }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
