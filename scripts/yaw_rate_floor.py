#!/usr/bin/env python3
"""What stops the wheel-speed yaw rate at +-2.5 % of its peak on the double lane change?

The kept yaw-rate estimator (`physics+vx`) is eq. 4's structure with the loaded-radius term,
fitted by least squares on the training manoeuvres: 1, omega_fl-omega_fr, omega_fl-omega_rl,
ay*vx. This script fits that structure, and the structure with one more term, on the training
logs (slalom + velocity profile, all their samples) and reports, on every test log, the share
of samples within +-2.5 % and +-5 % of the test's peak |yaw rate| and the RMSE [rad/s]:

  base        the structure (what `physics+vx` holds);
  +delta_sw   the steering-wheel angle (a static term the estimator could read);
  +d(ay)/dt   the rate of the lateral acceleration (the roll's transient);
  +vx d(ay)/dt the same times the speed;
  +loads      (Fz_fl - Fz_fr) vx from the simulator in place of ay*vx: the load transfer the
              rolling radius follows, which no sensor measures.

A term that closes the lane change's gap but breaks the 60 km/h tests was fitted where the
training runs cannot identify it: the paper's training set turns at one speed only (80 km/h).

    python3 scripts/yaw_rate_floor.py --logs out/logs
"""
import argparse
import csv
import math
import sys


def load(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    names = [c.split(" [")[0] for c in rows[0]]
    cols = {n: [] for n in names}
    for r in rows[1:]:
        for n, v in zip(names, r):
            cols[n].append(float(v))
    return cols


def gradient(y, t):
    n = len(y)
    out = [0.0] * n
    for k in range(n):
        a, b = max(k - 1, 0), min(k + 1, n - 1)
        out[k] = (y[b] - y[a]) / (t[b] - t[a]) if b > a else 0.0
    return out


def terms(c, extra):
    d1 = [a - b for a, b in zip(c["omega_fl"], c["omega_fr"])]
    d2 = [a - b for a, b in zip(c["omega_fl"], c["omega_rl"])]
    vx, ay = c["vx"], c["ay"]
    load = extra == "loads"
    third = (
        [(a - b) * v for a, b, v in zip(c["fz_fl"], c["fz_fr"], vx)]
        if load
        else [a * v for a, v in zip(ay, vx)]
    )
    cols = [[1.0] * len(d1), d1, d2, third]
    day = gradient(ay, c["t"])
    if extra == "delta_sw":
        cols.append(c["delta_sw"])
    elif extra == "day":
        cols.append(day)
    elif extra == "vx_day":
        cols.append([a * v for a, v in zip(day, vx)])
    return cols


def lstsq(cols, y):
    """Least squares by the normal equations (few columns), columns scaled to unit norm."""
    p = len(cols)
    scale = [math.sqrt(sum(v * v for v in col)) or 1.0 for col in cols]
    a = [[sum(x * z for x, z in zip(cols[i], cols[j])) / (scale[i] * scale[j]) for j in range(p)] for i in range(p)]
    b = [sum(x * v for x, v in zip(cols[i], y)) / scale[i] for i in range(p)]
    # Gaussian elimination with partial pivoting.
    for i in range(p):
        m = max(range(i, p), key=lambda r: abs(a[r][i]))
        a[i], a[m], b[i], b[m] = a[m], a[i], b[m], b[i]
        for r in range(i + 1, p):
            f = a[r][i] / a[i][i]
            for j in range(i, p):
                a[r][j] -= f * a[i][j]
            b[r] -= f * b[i]
    x = [0.0] * p
    for i in reversed(range(p)):
        x[i] = (b[i] - sum(a[i][j] * x[j] for j in range(i + 1, p))) / a[i][i]
    return [x[i] / scale[i] for i in range(p)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", required=True, help="the logs folder of `vestim reproduce --out OUT`")
    args = ap.parse_args()
    train = [load(f"{args.logs}/{n}.csv") for n in ("slalom", "velocity_profile")]
    tests = ["double_lane_change", "double_lane_change-slow", "double_lane_change-wet",
             "double_lane_change-loaded", "cease"]
    tlogs = {n: load(f"{args.logs}/{n}.csv") for n in tests}
    print("| structure | " + " | ".join(f"{n}: +-2.5 % / +-5 % / RMSE" for n in tests) + " |")
    print("|---" * (len(tests) + 1) + "|")
    for extra, label in [(None, "base (physics+vx)"), ("delta_sw", "+delta_sw"), ("day", "+d(ay)/dt"),
                         ("vx_day", "+vx d(ay)/dt"), ("loads", "(Fz_fl-Fz_fr) vx for ay vx")]:
        cols = [[] for _ in terms(train[0], extra)]
        y = []
        for c in train:
            for i, col in enumerate(terms(c, extra)):
                cols[i].extend(col)
            y.extend(c["yaw_rate"])
        coef = lstsq(cols, y)
        cells = []
        for n in tests:
            c = tlogs[n]
            tc = terms(c, extra)
            est = [sum(k * col[r] for k, col in zip(coef, tc)) for r in range(len(c["t"]))]
            e = [a - b for a, b in zip(est, c["yaw_rate"])]
            peak = max(abs(v) for v in c["yaw_rate"])
            w25 = 100 * sum(abs(v) <= 0.025 * peak for v in e) / len(e)
            w5 = 100 * sum(abs(v) <= 0.05 * peak for v in e) / len(e)
            rmse = math.sqrt(sum(v * v for v in e) / len(e))
            cells.append(f"{w25:.1f} / {w5:.1f} / {rmse:.4f}")
        print(f"| {label} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    try:
        main()
    except BrokenPipeError:
        sys.exit(0)
