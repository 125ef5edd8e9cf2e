#!/usr/bin/env python3
"""How well can ANY static map of (ax, ay) estimate Fz on a test manoeuvre?

The paper's Fz networks read ax and ay only, so they are static maps Fz = f(ax, ay). This script
fits least-squares polynomial maps of degree 1..5 in (ax, ay) per wheel and reports the total
error ||e - y|| / ||y|| (in %, the paper's Fig. 9/11 metric) on the double lane change (DLC):

  train  fitted on the training manoeuvres (slalom + velocity profile), as the networks are;
  self   fitted on the clean DLC itself: a lower bound for a static map on clean inputs;
  self+5 that same map with the paper's eq. 5 noise (each ax, ay sample times U[0.8, 1.2]),
         mean and spread over --draws draws;
  noisy  fitted on eq. 5-noisy copies of the DLC itself, judged on fresh draws: what a map
         that knows both the test manoeuvre and the noise could reach.

With --test another test log is judged instead of the DLC (cease, double_lane_change-slow, ...:
the file names in OUT/logs; the eq. 5 columns then use that log). With --max the script also
reports the max error max|e - y| / max|y| (the paper's Fig. 4 metric) of:

  train     the training fit above;
  minimax   the polynomial of that degree with the smallest max error on the clean test log
            itself (a linear programme, scipy's linprog): no static map of that degree does
            better on that log, however it was trained.

With --structure it prints instead, for every test log in --logs, the total and max error of
eq. 1's structure alone (1, ax, ay, ax*ay: the grey-box estimator's physical part, without its
residual network) fitted by least squares on the training manoeuvres.

With --phases it prints, for the --test log, where each wheel's error lies: per segment of the
test's manoeuvre file (assets/manoeuvres/TEST.toml, segments that end after a time), the RMS
and mean error and the share of the squared error of eq. 1's structure fitted on the training
manoeuvres, beside the same structure fitted on the test log itself. A phase that both fits
miss alike (gear shifts, pitch transients) is beyond any static map of (ax, ay); one that only
the training fit misses is what the training manoeuvres do not cover.

Compare the networks' figures in out/report.md (Table 3 and Table 5). Reads the logs that
`vestim reproduce --out OUT` writes:

    python3 scripts/fz_static_map_floor.py --logs out/logs [--test cease] [--max] [--seed 1] [--draws 20]
    python3 scripts/fz_static_map_floor.py --logs out/logs --test cease --phases
"""
import argparse, csv, os

import numpy as np

WHEELS = ["fl", "fr", "rl", "rr"]


def load(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    names = [c.split(" [")[0] for c in rows[0]]
    data = np.array(rows[1:], dtype=float)
    return {n: data[:, i] for i, n in enumerate(names)}


def features(ax, ay, degree):
    # Scaled to about [-1, 1] so the normal equations stay well conditioned.
    ax, ay = ax / 10.0, ay / 10.0
    cols = [np.ones_like(ax)]
    for d in range(1, degree + 1):
        cols += [ax**i * ay ** (d - i) for i in range(d + 1)]
    return np.column_stack(cols)


def total_pct(e, y):
    return 100.0 * np.linalg.norm(e - y) / np.linalg.norm(y)


def max_pct(e, y):
    return 100.0 * np.max(np.abs(e - y)) / np.max(np.abs(y))


def minimax(A, y):
    """The coefficients c minimising max|A c - y| (an LP in (c, t): minimise t, -t <= A c - y <= t)."""
    from scipy.optimize import linprog

    n, m = A.shape
    cost = np.zeros(m + 1)
    cost[-1] = 1.0
    ones = np.ones((n, 1))
    a_ub = np.vstack([np.hstack([A, -ones]), np.hstack([-A, -ones])])
    b_ub = np.concatenate([y, -y])
    bounds = [(None, None)] * m + [(0, None)]
    res = linprog(cost, A_ub=a_ub, b_ub=b_ub, bounds=bounds, method="highs")
    if not res.success:
        raise SystemExit(f"minimax fit failed: {res.message}")
    return res.x[:m]


def eq5(log, rng):
    u = 0.8 + 0.4 * rng.random((2, len(log["ax"])))
    return log["ax"] * u[0], log["ay"] * u[1]


def structure_table(folder):
    train = [load(os.path.join(folder, n + ".csv")) for n in ["slalom", "velocity_profile"]]
    tests = sorted(f[:-4] for f in os.listdir(folder) if f.endswith(".csv") and f[:-4] not in ("slalom", "velocity_profile"))
    print("wheel test                           total %   max %   [eq. 1's structure fitted on the training logs]")
    for w in WHEELS:
        c = np.linalg.lstsq(np.vstack([eq1_columns(l) for l in train]), np.concatenate([l["fz_" + w] for l in train]), rcond=None)[0]
        for n in tests:
            t = load(os.path.join(folder, n + ".csv"))
            e, y = eq1_columns(t) @ c, t["fz_" + w]
            print(f"{w:>5} {n:<30} {total_pct(e, y):8.2f} {max_pct(e, y):7.2f}")


def eq1_columns(l):
    return np.column_stack([np.ones_like(l["ax"]), l["ax"] / 10.0, l["ay"] / 10.0, l["ax"] * l["ay"] / 100.0])


def segments(test):
    """(name, start, end) of each segment of assets/manoeuvres/TEST.toml, in s."""
    import tomllib

    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "assets", "manoeuvres", test + ".toml")
    if not os.path.isfile(path):
        raise SystemExit(f"--phases: no manoeuvre file {path} for --test {test}")
    with open(path, "rb") as f:
        m = tomllib.load(f)
    out, t = [], 0.0
    for seg in m.get("segment", []):
        d = seg.get("until", {}).get("time")
        if d is None:
            raise SystemExit(f"--phases: segment {seg.get('name')!r} of {path} does not end after a time")
        out.append((seg.get("name", "?"), t, t + d))
        t += d
    return out


def phase_table(folder, test):
    train = [load(os.path.join(folder, n + ".csv")) for n in ["slalom", "velocity_profile"]]
    log = load(os.path.join(folder, test + ".csv"))
    t = log["t"]
    segs = segments(test)
    print(f"[eq. 1's structure on {test}: fitted on the training manoeuvres (train) and on {test} itself (self); error in N]")
    for w in WHEELS:
        y = log["fz_" + w]
        c = np.linalg.lstsq(np.vstack([eq1_columns(l) for l in train]), np.concatenate([l["fz_" + w] for l in train]), rcond=None)[0]
        a = eq1_columns(log)
        cs = np.linalg.lstsq(a, y, rcond=None)[0]
        e, es = a @ c - y, a @ cs - y
        print(f"{w}: total error train {total_pct(e + y, y):.2f} %, self {total_pct(es + y, y):.2f} %")
        print("   from    to  train rms   mean  share   self rms  share   segment")
        for name, a, b in segs:
            m = (t >= a - 1e-9) & (t < b - 1e-9)
            if not m.any():
                continue
            rms = lambda v: np.sqrt(np.mean(v[m] ** 2))
            print(
                f"  {a:5.1f} {b:5.1f} {rms(e):10.1f} {np.mean(e[m]):6.1f} {np.sum(e[m] ** 2) / np.sum(e ** 2):6.2f}"
                f" {rms(es):10.1f} {np.sum(es[m] ** 2) / np.sum(es ** 2):6.2f}   {name}"
            )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--logs", default="out/logs", help="folder with the reproduce run's logs")
    ap.add_argument("--seed", type=int, default=1, help="seed of the noise draws")
    ap.add_argument("--draws", type=int, default=20, help="noise draws per judgement")
    ap.add_argument("--degrees", default="1,3,5", help="polynomial degrees to fit")
    ap.add_argument("--test", default="double_lane_change", help="test log to judge (a file name in --logs, without .csv)")
    ap.add_argument("--max", action="store_true", help="also the max error: training fit and minimax fit on the test log")
    ap.add_argument("--structure", action="store_true", help="eq. 1's structure fitted on the training logs, judged on every test log")
    ap.add_argument("--phases", action="store_true", help="where eq. 1's structure errs on --test, per segment of its manoeuvre file")
    a = ap.parse_args()
    if a.phases:
        return phase_table(a.logs, a.test)
    if a.structure:
        return structure_table(a.logs)
    logs = {n: load(os.path.join(a.logs, n + ".csv")) for n in ["slalom", "velocity_profile", a.test]}
    train = [logs["slalom"], logs["velocity_profile"]]
    dlc = logs[a.test]
    rng = np.random.default_rng(a.seed)
    extra = "  max: train minimax" if a.max else ""
    print(f"wheel degree   train    self  self+5 (spread)   noisy (spread){extra}   [total error on {a.test}, %]")
    for w in WHEELS:
        y = dlc["fz_" + w]
        for deg in [int(d) for d in a.degrees.split(",")]:
            A = np.vstack([features(l["ax"], l["ay"], deg) for l in train])
            c_train = np.linalg.lstsq(A, np.concatenate([l["fz_" + w] for l in train]), rcond=None)[0]
            c_self = np.linalg.lstsq(features(dlc["ax"], dlc["ay"], deg), y, rcond=None)[0]
            noisy_fit = [features(*eq5(dlc, rng), deg) for _ in range(a.draws)]
            c_noisy = np.linalg.lstsq(np.vstack(noisy_fit), np.tile(y, a.draws), rcond=None)[0]
            judge = lambda c: [total_pct(features(*eq5(dlc, rng), deg) @ c, y) for _ in range(a.draws)]
            s5, sn = judge(c_self), judge(c_noisy)
            clean = features(dlc["ax"], dlc["ay"], deg)
            line = (
                f"{w:>5} {deg:>6} {total_pct(clean @ c_train, y):7.2f} "
                f"{total_pct(clean @ c_self, y):7.2f} "
                f"{np.mean(s5):7.2f} ({np.std(s5):.2f}) {np.mean(sn):9.2f} ({np.std(sn):.2f})"
            )
            if a.max:
                line += f"  {max_pct(clean @ c_train, y):9.2f} {max_pct(clean @ minimax(clean, y), y):7.2f}"
            print(line)


if __name__ == "__main__":
    main()
