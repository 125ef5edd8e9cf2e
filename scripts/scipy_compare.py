#!/usr/bin/env python3
"""scipy's BFGS against vestim's on the same network, data and starting point.

The problem is the peers' (shared/peers/common.py: their data and starting weights, written by
`scripts/peers_problem.py` into target/peers-problem); vestim's `benches/programs/scipy_problem.rs`
loads it, exports it as problem.json and trains vestim's BFGS (Moré-Thuente line search, CPU
engine) on it. scipy minimises the peers' loss 0.5 mean(r^2) with
`scipy.optimize.minimize(method="BFGS", jac=True)` (its defaults: gtol 1e-5 on the gradient's
max-norm, the MINPACK line search with c1 = 1e-4, c2 = 0.9); the loss and gradient are
vectorised numpy. Then vestim is run again with scipy's final loss as its goal, to count the
evaluations it needs to match it, and both run until the loss reaches --target (scipy with gtol
1e-12 and a callback that stops it there) to compare times. Every loss is in the peers' units.

    python3 scripts/peers_problem.py --peers ../shared/peers
    python3 scripts/scipy_compare.py --inputs 2 --hidden 19 [--out out/scipy]

Prints one table row per run; writes `compare.json` into the output folder.
"""
import argparse, json, os, subprocess, sys, time

import numpy as np
from scipy.optimize import minimize


def unpack(p, ni, nh):
    w1 = p[: nh * ni].reshape(nh, ni)
    b1 = p[nh * ni : nh * ni + nh]
    w2 = p[nh * ni + nh : nh * ni + 2 * nh]
    b2 = p[nh * ni + 2 * nh]
    return w1, b1, w2, b2


def make_fg(x, y, ni, nh):
    n = len(y)

    def fg(p):
        w1, b1, w2, b2 = unpack(p, ni, nh)
        a = x @ w1.T + b1  # (n, H)
        t = np.tanh(a)
        r = t @ w2 + b2 - y
        loss = 0.5 * (r @ r) / n
        e = r / n
        gw2 = t.T @ e
        d = (e[:, None] * w2) * (1.0 - t * t)
        gw1 = d.T @ x
        gb1 = d.sum(axis=0)
        return loss, np.concatenate([gw1.ravel(), gb1, gw2, [e.sum()]])

    return fg


def run_vestim(args, goal, out, epochs, min_grad):
    cmd = [args.example, "--inputs", str(args.inputs), "--hidden", str(args.hidden),
           "--out", out, "--goal", repr(goal), "--epochs", str(epochs),
           "--min-grad", repr(min_grad), "--repeat", str(args.repeat)]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    with open(os.path.join(out, "vestim.json")) as f:
        return json.load(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--inputs", type=int, default=2)
    ap.add_argument("--hidden", type=int, default=19)
    ap.add_argument("--repeat", type=int, default=3, help="timed repetitions (best kept)")
    ap.add_argument("--target", type=float, default=3.15e-7,
                    help="loss (0.5 mean r^2) for the time-to-target runs")
    ap.add_argument("--out", default="out/scipy")
    ap.add_argument("--example", default="target/release/examples/scipy_problem",
                    help="built with: cargo build --release --no-default-features --example scipy_problem")
    args = ap.parse_args()
    out = os.path.join(args.out, f"I{args.inputs}_H{args.hidden}_peers")
    os.makedirs(out, exist_ok=True)

    # vestim's own run (trainbfg-like: gradient 2-norm 1e-6 or 5000 iterations); writes problem.json.
    free = run_vestim(args, 0.0, out, 5000, 1e-6)
    with open(os.path.join(out, "problem.json")) as f:
        prob = json.load(f)
    ni, nh = prob["inputs"], prob["hidden"]
    x = np.array(prob["x"]).reshape(-1, ni)
    y = np.array(prob["y"])
    p0 = np.array(prob["start"])
    fg = make_fg(x, y, ni, nh)
    l0 = fg(p0)[0]
    if abs(l0 - prob["initial_loss"]) > 1e-12 * abs(l0):
        sys.exit(f"initial loss {l0} here, {prob['initial_loss']} in vestim's problem.json")

    # numpy's loss + gradient, the per-evaluation baseline.
    reps = 200
    fg(p0)
    t0 = time.perf_counter()
    for _ in range(reps):
        fg(p0)
    numpy_eval = (time.perf_counter() - t0) / reps

    def scipy_run(gtol, stop_at):
        """Best of --repeat scipy BFGS runs; with `stop_at` the run ends when f <= stop_at."""
        best = None
        for _ in range(args.repeat):
            count = {"nfev": 0}

            def f_counted(p):
                count["nfev"] += 1
                return fg(p)

            def cb(intermediate_result):
                if stop_at is not None and intermediate_result.fun <= stop_at:
                    raise StopIteration

            t0 = time.perf_counter()
            res = minimize(f_counted, p0, jac=True, method="BFGS", callback=cb,
                           options={"maxiter": 20000, "gtol": gtol})
            dt = time.perf_counter() - t0
            if best is None or dt < best["seconds"]:
                best = {"seconds": dt, "final_loss": float(res.fun), "nfev": count["nfev"],
                        "nit": int(res.nit), "message": str(res.message)}
        return best

    # scipy BFGS with its defaults (gtol 1e-5), and run on (gtol 1e-12) until --target.
    best = scipy_run(1e-5, None)
    to_target_scipy = scipy_run(1e-12, args.target)

    # vestim with scipy's final loss as its goal, and with --target as its goal.
    match = run_vestim(args, best["final_loss"], os.path.join(out, "match"), 5000, 0.0)
    to_target = run_vestim(args, args.target, os.path.join(out, "target"), 5000, 0.0)

    report = {"problem": {"inputs": ni, "hidden": nh, "samples": len(y), "start": "peers",
                          "initial_loss": l0, "loss": "0.5 mean r^2"},
              "numpy_loss_grad_seconds": numpy_eval, "scipy": best, "scipy_to_target": to_target_scipy,
              "vestim_free": free,
              "vestim_match_scipy": match, "vestim_to_target": to_target, "target": args.target}
    for k in ("vestim_free", "vestim_match_scipy", "vestim_to_target"):
        report[k].pop("loss", None)
    with open(os.path.join(out, "compare.json"), "w") as f:
        json.dump(report, f, indent=1)

    print(f"problem I={ni} H={nh} N={len(y)}, the peers' start (loss {l0:.6f}, 0.5 mean r^2); "
          f"numpy loss+grad {numpy_eval*1e3:.3f} ms")
    print(f"{'run':<28}{'final loss':>12}{'iters':>7}{'evals':>7}{'seconds':>10}  stop")
    print(f"{'scipy BFGS (defaults)':<28}{best['final_loss']:>12.4e}{best['nit']:>7}{best['nfev']:>7}{best['seconds']:>10.4f}  {best['message']}")
    for name, r in (("vestim (min_grad 1e-6)", free), ("vestim (goal = scipy loss)", match),
                    (f"vestim (goal = {args.target:g})", to_target)):
        print(f"{name:<28}{r['final_loss']:>12.4e}{r['iterations']:>7}{r['evaluations']:>7}{r['seconds']:>10.4f}  {r['stop']}")
    t = to_target_scipy
    print(f"{'scipy BFGS (to ' + format(args.target, 'g') + ')':<28}{t['final_loss']:>12.4e}{t['nit']:>7}{t['nfev']:>7}{t['seconds']:>10.4f}  {t['message']}")
    per = to_target["seconds"] / max(to_target["evaluations"], 1)
    print(f"vestim per evaluation {per*1e3:.3f} ms (numpy {numpy_eval*1e3:.3f} ms: {numpy_eval/per:.1f}x); "
          f"time to {args.target:g}: scipy/vestim = {t['seconds']/to_target['seconds']:.1f}x; "
          f"evaluations to scipy's final loss: vestim {match['evaluations']} vs scipy {best['nfev']}")


if __name__ == "__main__":
    sys.exit(main())
