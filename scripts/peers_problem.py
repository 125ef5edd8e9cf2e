#!/usr/bin/env python3
"""Writes the peers' benchmark problem (data and starting weights) for vestim's benches.

The peers (`../shared/peers/common.py`) define the problem with numpy's `default_rng(0)`:

    X = rng.uniform(-1, 1, size=(N, I))              (one call, row-major)
    y = sin(2 x0) cos(x1) + 0.3 x0 x1  (+ 0.2 x2^2 when I == 3)
    init, a fresh default_rng(0), in this order:
        W1 ~ N(0, 1/sqrt(I)) (H x I), b1 ~ N(0, 1/sqrt(I)) (H), W2 ~ N(0, 1/sqrt(H)) (H),
        b2 ~ N(0, 1/sqrt(H)) (1)
    theta = [W1 row-major | b1 | W2 | b2]             (vestim's own layout, src/nn/layout.rs)
    loss  = 0.5 mean((y_hat - y)^2)                   (vestim's engines compute mean(r^2))

This script repeats `make_data` and `init_params` (the same numpy calls) and, when the peers'
folder is there, checks bit for bit that its arrays equal those of `common.py`. For every
case (I=2,H=19), (I=3,H=53), (I=2,H=40) and the scan (I=2, H=1..60), N=10000, it writes
little-endian f64 files into the output folder (default target/peers-problem):

    data_I{I}_N{N}_x.f64     N*I values, sample-major (x[n*I + i])
    data_I{I}_N{N}_y.f64     N values
    theta_I{I}_H{H}.f64      P = H*I + 2H + 1 values
    manifest.json            the files, the cases and each start's loss in the peers' units
                             (0.5 mean r^2), which the Rust loader checks against its engine

    python3 scripts/peers_problem.py [--peers ../shared/peers] [--out target/peers-problem]

Needs numpy only. The Rust side is benches/common/peers_problem.rs.
"""
import argparse
import hashlib
import importlib.util
import json
import os
import sys

import numpy as np

CASES = [(2, 19, 10000), (3, 53, 10000), (2, 40, 10000)]
SCAN_I, SCAN_N, SCAN_HS = 2, 10000, list(range(1, 61))


def make_data(I, N):
    """common.make_data (float64)."""
    rng = np.random.default_rng(0)
    X = rng.uniform(-1.0, 1.0, size=(N, I))
    y = np.sin(2.0 * X[:, 0]) * np.cos(X[:, 1]) + 0.3 * X[:, 0] * X[:, 1]
    if I == 3:
        y = y + 0.2 * X[:, 2] ** 2
    elif I != 2:
        raise ValueError("the peers' target is defined for I = 2 or 3 only")
    return np.ascontiguousarray(X, dtype=np.float64), np.ascontiguousarray(y, dtype=np.float64)


def init_params(I, H):
    """common.init_params (float64)."""
    rng = np.random.default_rng(0)
    W1 = rng.normal(0.0, 1.0 / np.sqrt(I), size=(H, I))
    b1 = rng.normal(0.0, 1.0 / np.sqrt(I), size=H)
    W2 = rng.normal(0.0, 1.0 / np.sqrt(H), size=H)
    b2 = rng.normal(0.0, 1.0 / np.sqrt(H), size=1)
    return np.concatenate([W1.ravel(), b1, W2, b2]).astype(np.float64)


def peers_loss(theta, X, y, I, H):
    """0.5 mean(r^2), the peers' loss (common.loss_only)."""
    k = H * I
    A = np.tanh(X @ theta[:k].reshape(H, I).T + theta[k:k + H])
    r = A @ theta[k + H:k + 2 * H] + theta[k + 2 * H] - y
    return 0.5 * float(r @ r) / len(y)


def load_common(folder):
    path = os.path.join(folder, "common.py")
    if not os.path.isfile(path):
        return None
    spec = importlib.util.spec_from_file_location("peers_common", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def write(path, a):
    a = np.ascontiguousarray(a, dtype="<f8")
    with open(path + ".tmp", "wb") as f:
        f.write(a.tobytes())
    os.replace(path + ".tmp", path)
    return hashlib.sha256(a.tobytes()).hexdigest()


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--peers", default=os.environ.get("PEERS", "../shared/peers"),
                    help="the peers' folder (common.py); default $PEERS or ../shared/peers")
    ap.add_argument("--out", default="target/peers-problem")
    ap.add_argument("--require-peers", action="store_true",
                    help="fail if common.py is not found (else the check is skipped with a note)")
    a = ap.parse_args()
    common = load_common(a.peers)
    if common is None:
        msg = f"no common.py in {a.peers}: arrays not checked against the peers'"
        if a.require_peers:
            sys.exit(f"error: {msg}")
        print(f"note: {msg}", file=sys.stderr)
    os.makedirs(a.out, exist_ok=True)

    datasets = {(I, N) for I, _, N in CASES} | {(SCAN_I, SCAN_N)}
    nets = {(I, H, N) for I, H, N in CASES} | {(SCAN_I, H, SCAN_N) for H in SCAN_HS}
    manifest = {
        "what": "the peers' benchmark problem (shared/peers/common.py), written by scripts/peers_problem.py",
        "numpy": np.__version__,
        "checked_against": os.path.abspath(os.path.join(a.peers, "common.py")) if common else None,
        "loss": "0.5 mean((y_hat - y)^2)",
        "flops_per_sample": "4IH + 9H + 5 + H tanh (tanh counted as one flop)",
        "cases": [{"inputs": I, "hidden": H, "samples": N} for I, H, N in CASES],
        "scan": {"inputs": SCAN_I, "samples": SCAN_N, "hidden": SCAN_HS},
        "data": {},
        "theta": {},
    }
    data = {}
    for I, N in sorted(datasets):
        X, y = make_data(I, N)
        if common is not None:
            Xc, yc = common.make_data(I, N)
            if not (np.array_equal(X, Xc) and np.array_equal(y, yc)):
                sys.exit(f"error: data I={I} N={N} differs from {a.peers}/common.py")
        data[(I, N)] = (X, y)
        name = f"data_I{I}_N{N}"
        manifest["data"][name] = {
            "inputs": I, "samples": N,
            "x": name + "_x.f64", "x_sha256": write(os.path.join(a.out, name + "_x.f64"), X),
            "y": name + "_y.f64", "y_sha256": write(os.path.join(a.out, name + "_y.f64"), y),
        }
    for I, H, N in sorted(nets):
        th = init_params(I, H)
        if common is not None and not np.array_equal(th, common.init_params(I, H)):
            sys.exit(f"error: start I={I} H={H} differs from {a.peers}/common.py")
        X, y = data[(I, N)]
        loss = peers_loss(th, X, y, I, H)
        if common is not None:
            lc = common.loss_only(th, X, y, I, H)
            if abs(lc - loss) > 1e-14 * abs(lc):
                sys.exit(f"error: initial loss I={I} H={H}: {loss} here, {lc} in common.py")
        name = f"theta_I{I}_H{H}"
        manifest["theta"][name] = {
            "inputs": I, "hidden": H, "file": name + ".f64", "params": len(th),
            "sha256": write(os.path.join(a.out, name + ".f64"), th),
            "initial_loss": {f"data_I{I}_N{N}": loss},
        }
    with open(os.path.join(a.out, "manifest.json.tmp"), "w") as f:
        json.dump(manifest, f, indent=1)
    os.replace(os.path.join(a.out, "manifest.json.tmp"), os.path.join(a.out, "manifest.json"))
    checked = "checked against common.py" if common else "NOT checked against common.py"
    print(f"wrote {len(datasets)} data sets and {len(nets)} starts to {a.out} ({checked})")


if __name__ == "__main__":
    main()
