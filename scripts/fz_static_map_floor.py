#!/usr/bin/env python3
"""How well can ANY static map of (ax, ay) estimate Fz on the double lane change?

The paper's Fz networks read ax and ay only, so they are static maps Fz = f(ax, ay). This script
fits least-squares polynomial maps of degree 1..5 in (ax, ay) per wheel and reports the total
error ||e - y|| / ||y|| (in %, the paper's Fig. 9/11 metric) on the double lane change (DLC):

  train  fitted on the training manoeuvres (slalom + velocity profile), as the networks are;
  self   fitted on the clean DLC itself: a lower bound for a static map on clean inputs;
  self+5 that same map with the paper's eq. 5 noise (each ax, ay sample times U[0.8, 1.2]),
         mean and spread over --draws draws;
  noisy  fitted on eq. 5-noisy copies of the DLC itself, judged on fresh draws: what a map
         that knows both the test manoeuvre and the noise could reach.

Compare the networks' figures in out/report.md (Table 3 and Table 5). Reads the logs that
`vestim reproduce --out OUT` writes:

    python3 scripts/fz_static_map_floor.py --logs out/logs [--seed 1] [--draws 20]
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


def eq5(log, rng):
    u = 0.8 + 0.4 * rng.random((2, len(log["ax"])))
    return log["ax"] * u[0], log["ay"] * u[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--logs", default="out/logs", help="folder with the reproduce run's logs")
    ap.add_argument("--seed", type=int, default=1, help="seed of the noise draws")
    ap.add_argument("--draws", type=int, default=20, help="noise draws per judgement")
    ap.add_argument("--degrees", default="1,3,5", help="polynomial degrees to fit")
    a = ap.parse_args()
    logs = {n: load(os.path.join(a.logs, n + ".csv")) for n in ["slalom", "velocity_profile", "double_lane_change"]}
    train = [logs["slalom"], logs["velocity_profile"]]
    dlc = logs["double_lane_change"]
    rng = np.random.default_rng(a.seed)
    print("wheel degree   train    self  self+5 (spread)   noisy (spread)   [total error on the DLC, %]")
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
            print(
                f"{w:>5} {deg:>6} {total_pct(features(dlc['ax'], dlc['ay'], deg) @ c_train, y):7.2f} "
                f"{total_pct(features(dlc['ax'], dlc['ay'], deg) @ c_self, y):7.2f} "
                f"{np.mean(s5):7.2f} ({np.std(s5):.2f}) {np.mean(sn):9.2f} ({np.std(sn):.2f})"
            )


if __name__ == "__main__":
    main()
