#!/usr/bin/env python3
"""Issue 19's ratio table: vestim against the peers (shared/peers) on this host, in one command.

Builds vestim's side (`benches/programs/peer_bench.rs`, release, CPU only) and writes the peers'
problem (`scripts/peers_problem.py`: their data and starting weights), then runs vestim and the
peers *interleaved* (vestim, a peer, vestim, the next peer, vestim ...; each peer's ratio uses
the mean of the vestim runs on either side of it) and prints the table as markdown, with the
CPU model at the top; the markdown, a JSON of every figure and each program's own JSON go into
--out. Parts (--only, comma-separated):

  gradient  loss + gradient per call, three cases, 1 and 2 threads: vestim against
            bench_numpy.py (f64/f32, 1/2 BLAS threads) and torch's hand-written and autograd
            loss + gradient (f32/f64, 1/2 threads; bench_torch.py's fg_manual / fg_autograd,
            timed with common.time_per_call as bench_torch.py does); vestim's loss-only call too
  single    one network to scipy's final loss: bench_scipy.py --methods BFGS --threads 1
            (maxiter 500, gtol 1e-6), then vestim with that loss as its goal, per case
  scan      the 60-network scan I=2, H=1..60: vestim (500 iterations, min_grad 0) against
            scipy BFGS on 2 processes (bench_scipy.py's scan_parallel) and bench_torch.py's
            batched BFGS (batched_bfgs, f32 and f64, 2 threads); final losses network by network

The peers' parts that bench_scipy.py / bench_torch.py cannot run alone (the 2-process scan
without the sequential one, the torch per-call timings without the LBFGS runs, the batched BFGS
without LBFGS) are run by importing those scripts and calling their own functions with their own
settings (`--peer-part`, internal). --quick: fewer timing rounds, one scipy run, and scans of
50 iterations (vestim, scipy and torch alike; ratios then say little about the 500-iteration
scan). Full run: about 1 min (gradient, plus ~2 min with torch), 1 min (single), 8-10 min (scan,
of which torch f64 ~4 min). Nothing else should run on the machine meanwhile.

    python3 scripts/peer_ratios.py [--peers ../shared/peers] [--python /tmp/peers-venv/bin/python]
                                   [--only gradient,single,scan] [--quick] [--out out/peer-ratios]
                                   [--vestim PATH] [--no-build]

The peers' folder also comes from $PEERS, their python (numpy, scipy, threadpoolctl, torch if
installed) from $PEERS_PYTHON; default /tmp/peers-venv/bin/python when it exists.
"""
import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASES = [(2, 19, 10000), (3, 53, 10000), (2, 40, 10000)]


def case_name(I, H, N):
    return f"I={I},H={H},N={N}"


# ------------------------------------------------------------------ the peers' own functions
def peer_part(args):
    """Runs one peer measurement in this process by calling the peers' functions (internal)."""
    sys.path.insert(0, os.path.abspath(args.peers))
    import common  # noqa: E402  (the peers' module)
    out = {"part": args.peer_part}
    if args.peer_part == "scipy-scan":
        import multiprocessing as mp
        import bench_scipy
        bench_scipy.OPTS["BFGS"] = dict(bench_scipy.OPTS["BFGS"], maxiter=args.scan_maxiter)
        with mp.get_context("fork").Pool(2, initializer=bench_scipy._worker_init) as pool:
            pool.map(bench_scipy._worker, [("BFGS", 2, 1, 10000)] * 2)  # warm-up, as bench_scipy
            wall, per_h = bench_scipy.scan_parallel("BFGS", common.SCAN_I, common.SCAN_N, pool)
        out.update({"how": "2 processes x 1 BLAS thread (bench_scipy.scan_parallel)",
                    "options": bench_scipy.OPTS["BFGS"], "wall": wall,
                    "per_H": {str(h): {k: r[k] for k in ("wall", "nit", "nfev", "loss", "status")}
                              for h, r in per_h.items()}})
    elif args.peer_part in ("torch-fg", "torch-scan"):
        import torch
        import bench_torch
        out["torch"] = torch.__version__
        if args.peer_part == "torch-fg":
            res = {}
            for I, H, N in common.CASES:
                for dn, dt in bench_torch.DT.items():
                    X, y, th = bench_torch.tensors(I, H, N, dt)
                    for thr in (2, 1):
                        torch.set_num_threads(thr)
                        for impl, fn in (("autograd", bench_torch.fg_autograd),
                                         ("manual", bench_torch.fg_manual)):
                            t = common.time_per_call(lambda: fn(th, X, y, I, H), rounds=args.rounds,
                                                     min_time=args.min_time)
                            res[f"{case_name(I, H, N)}|{dn}|t{thr}|{impl}"] = t
                print(f"  torch fg {case_name(I, H, N)} done", file=sys.stderr, flush=True)
            out["fg"] = res
        else:
            torch.set_num_threads(2)
            out["scan"] = {}
            for dn in ("float32", "float64"):
                B = bench_torch.Batched(common.SCAN_I, common.SCAN_HS, common.SCAN_N, bench_torch.DT[dn])
                t0 = time.perf_counter()
                rb = bench_torch.batched_bfgs(B, maxiter=args.scan_maxiter)
                w = time.perf_counter() - t0
                out["scan"][dn] = {"wall": w, "maxiter": args.scan_maxiter, "threads": 2,
                                   "calls": rb["calls"], "per_H_loss": rb["loss"].tolist(),
                                   "nit": rb["nit"].tolist(), "net_evals": rb["net_evals"].tolist()}
                print(f"  torch batched BFGS {dn}: {w:.2f} s", file=sys.stderr, flush=True)
    else:
        sys.exit(f"unknown --peer-part {args.peer_part}")
    with open(args.json, "w") as f:
        json.dump(out, f, indent=1)


# ------------------------------------------------------------------ driver
def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            info = f.read()
    except OSError:
        return platform.processor() or "unknown CPU", ""
    model = next((ln.split(":", 1)[1].strip() for ln in info.splitlines() if ln.startswith("model name")),
                 "unknown CPU")
    flags = next((ln.split(":", 1)[1].split() for ln in info.splitlines() if ln.startswith("flags")), [])
    isa = "avx512f" if "avx512f" in flags else ("avx2+fma" if "avx2" in flags and "fma" in flags else "no avx2")
    return model, isa


def loadavg():
    try:
        with open("/proc/loadavg") as f:
            return " ".join(f.read().split()[:3])
    except OSError:
        return "?"


class Runner:
    def __init__(self, a):
        self.a = a
        self.log = []

    def run(self, name, cmd, json_path=None):
        print(f"== {name}: {' '.join(cmd)}", file=sys.stderr, flush=True)
        t0 = time.time()
        with open(os.path.join(self.a.out, name + ".log"), "w") as logf:
            p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
            logf.write(p.stdout)
        self.log.append({"name": name, "cmd": cmd, "seconds": time.time() - t0, "rc": p.returncode,
                         "load": loadavg()})
        if p.returncode != 0:
            sys.exit(f"error: {name} failed (exit {p.returncode}); see {self.a.out}/{name}.log:\n"
                     + p.stdout[-2000:])
        if json_path is None:
            return None
        with open(json_path) as f:
            return json.load(f)

    def vestim(self, name, *args):
        path = os.path.join(self.a.out, name + ".json")
        return self.run(name, [self.a.vestim, *args, "--json", path], path)

    def peer_script(self, name, script, *args):
        path = os.path.join(self.a.out, name + ".json")
        return self.run(name, [self.a.python, os.path.join(self.a.peers, script), *args, "--json", path], path)

    def peer_part(self, name, part, *args):
        path = os.path.join(self.a.out, name + ".json")
        return self.run(name, [self.a.python, os.path.abspath(__file__), "--peers", self.a.peers,
                               "--peer-part", part, "--json", path, *args], path)


def build(a):
    if a.vestim:
        return a.vestim
    cmd = ["cargo", "build", "--release", "--no-default-features", "--example", "peer_bench",
           "--message-format=json"]
    print("== building: " + " ".join(cmd), file=sys.stderr, flush=True)
    p = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    if p.returncode != 0:
        sys.exit("error: the build failed; run `cargo build --release --no-default-features "
                 "--example peer_bench` to see why")
    exe = None
    for line in p.stdout.splitlines():
        try:
            m = json.loads(line)
        except ValueError:
            continue
        if m.get("reason") == "compiler-artifact" and m.get("target", {}).get("name") == "peer_bench":
            exe = m.get("executable") or exe
    if not exe:
        sys.exit("error: cargo did not report the peer_bench executable")
    return exe


def ratio(peer, ours):
    return peer / ours if ours and peer == peer else float("nan")


def fmt_t(sec):
    if sec != sec:
        return "-"
    if sec < 1e-3:
        return f"{sec * 1e6:.0f} us"
    if sec < 1.0:
        return f"{sec * 1e3:.2f} ms"
    return f"{sec:.2f} s"


def fx(r):
    return "-" if r != r else f"{r:.1f}x"


def gradient_part(a, R, res, md):
    q = ["--rounds", "3", "--min-time", "0.05"] if a.quick else []

    def both(k):
        """vestim's f64 engine, then its f32 engine, back to back."""
        return (R.vestim(f"vestim_gradient_{k}", "gradient", *q),
                R.vestim(f"vestim_gradient_f32_{k}", "gradient", "--precision", "f32", *q))

    v = [both(0)]
    numpy = R.peer_script("numpy", "bench_numpy.py", *q)
    v.append(both(1))
    torch = None
    if a.torch:
        torch = R.peer_part("torch_fg", "torch-fg", *(["--rounds", "3", "--min-time", "0.05"] if a.quick
                                                      else ["--rounds", "7", "--min-time", "0.2"]))
        v.append(both(2))

    def vt(k, runs, p):
        return statistics.mean(r[p]["cases"][k]["median"] for r in runs)

    rows = []
    md.append("\n### Loss + gradient per call (median of rounds; vestim: mean of the runs next to each peer)\n")
    md.append(f"vestim engines: {v[0][0]['engine']} and {v[0][1]['engine']}.\n")
    md.append("| case | vestim f64 1 thr | vestim f64 2 thr | vestim f32 1 thr | vestim f32 2 thr | "
              "vestim f64 loss only, 2 thr | numpy f64 1 thr | 1 thr f64: vs numpy f64 | numpy f64 / f32, 2 thr | "
              "torch f32 manual / autograd, 2 thr | fastest peer (any dtype, impl, threads) | "
              "2 thr: f64 / f32 vs fastest peer |")
    md.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for I, H, N in CASES:
        c = case_name(I, H, N)
        k1, k2 = f"{c}|loss_grad|t1", f"{c}|loss_grad|t2"
        vn1, vn2 = vt(k1, v[:2], 0), vt(k2, v[:2], 0)
        wn1, wn2 = vt(k1, v[:2], 1), vt(k2, v[:2], 1)
        vonly = statistics.median(r[0]["cases"][f"{c}|loss_only|t2"]["median"] for r in v)
        peers = {f"numpy {dt} {t} thr": numpy["cases"][f"{c}|{dt}|t{t}"]["median"]
                 for dt in ("float64", "float32") for t in (1, 2)}
        if torch:
            for kk, t in torch["fg"].items():
                cc, dt, thr, impl = kk.split("|")
                if cc == c:
                    peers[f"torch {dt} {impl} {thr[1:]} thr"] = t["median"]
        fastest = min(peers, key=peers.get)
        # The fastest peer's ratio uses the vestim runs next to it.
        near = v[1:3] if (torch and fastest.startswith("torch")) else v[:2]
        vf, wf = vt(k2, near, 0), vt(k2, near, 1)
        row = {"case": c, "vestim_f64_t1": vn1, "vestim_f64_t2": vn2, "vestim_f32_t1": wn1,
               "vestim_f32_t2": wn2, "vestim_f64_loss_only_t2": vonly, "peers": peers, "fastest_peer": fastest,
               "ratio_f64_t1_vs_numpy_f64_t1": ratio(peers["numpy float64 1 thr"], vn1),
               "ratio_f64_t2_vs_fastest_peer": ratio(peers[fastest], vf),
               "ratio_f32_t2_vs_fastest_peer": ratio(peers[fastest], wf)}
        rows.append(row)
        tf = "-"
        if torch:
            tf = (f"{fmt_t(peers.get('torch float32 manual 2 thr', float('nan')))} / "
                  f"{fmt_t(peers.get('torch float32 autograd 2 thr', float('nan')))}")
        md.append(f"| {c} | {fmt_t(vn1)} | {fmt_t(vn2)} | {fmt_t(wn1)} | {fmt_t(wn2)} | {fmt_t(vonly)} | "
                  f"{fmt_t(peers['numpy float64 1 thr'])} | {fx(row['ratio_f64_t1_vs_numpy_f64_t1'])} | "
                  f"{fmt_t(peers['numpy float64 2 thr'])} / {fmt_t(peers['numpy float32 2 thr'])} | {tf} | "
                  f"{fastest}: {fmt_t(peers[fastest])} | {fx(row['ratio_f64_t2_vs_fastest_peer'])} / "
                  f"{fx(row['ratio_f32_t2_vs_fastest_peer'])} |")
    if not torch:
        md.append("\n(torch: not installed in the peers' python, left out of the fastest peer)")
    md.append("\nTargets (issue 19): 1 thread at least 10x numpy f64; 2 threads at least 5x the fastest peer.")
    res["gradient"] = rows


def single_part(a, R, res, md):
    reps = "1" if a.quick else "3"
    sc = R.peer_script("scipy_cases", "bench_scipy.py", "--no-scan", "--methods", "BFGS", "--threads", "1",
                       "--repeats", reps)
    goals = []
    for I, H, N in CASES:
        r = sc["cases"][f"BFGS|{case_name(I, H, N)}|t1"]
        goals += ["--goal", f"{I},{H},{r['loss']!r}"]
    v = R.vestim("vestim_single", "single", "--repeat", reps, *goals)
    md.append("\n### One network to scipy's final loss (scipy BFGS maxiter 500, gtol 1e-6, 1 BLAS thread; "
              f"vestim: engine {v['engine']}; median wall)\n")
    md.append("| case | scipy: loss / nit / nfev / s | vestim to that loss: nit / nfev / s | ratio |")
    md.append("|---|---|---|---|")
    rows = []
    for I, H, N in CASES:
        c = case_name(I, H, N)
        s = sc["cases"][f"BFGS|{c}|t1"]
        o = v["cases"][c]
        rr = ratio(s["median_wall"], o["median_wall"]) if o["reached"] else float("nan")
        rows.append({"case": c, "scipy": {k: s[k] for k in ("loss", "nit", "nfev", "median_wall", "message")},
                     "vestim": o, "ratio": rr})
        reached = "" if o["reached"] else f" (not reached: {o['final_loss']:.3e}, {o['stop']})"
        md.append(f"| {c} | {s['loss']:.4e} / {s['nit']} / {s['nfev']} / {fmt_t(s['median_wall'])} | "
                  f"{o['iterations']} / {o['evaluations']} / {fmt_t(o['median_wall'])}{reached} | {fx(rr)} |")
    md.append("\nTarget (issue 19): at least 10x on every case.")
    res["single"] = rows


def losses_vs(ours, theirs):
    """Network by network: how many of vestim's final losses are <= the peer's, and the median
    of vestim / peer."""
    hs = sorted(int(h) for h in ours)
    q = [ours[str(h)]["loss"] / theirs[h] for h in hs if theirs.get(h, 0) > 0]
    better = sum(1 for h in hs if ours[str(h)]["loss"] <= theirs[h])
    return better, len(hs), (statistics.median(q) if q else float("nan"))


def scan_part(a, R, res, md):
    it = "50" if a.quick else "500"

    def both(k):
        """vestim's f64 engine, then its f32 engine, back to back."""
        return (R.vestim(f"vestim_scan_{k}", "scan", "--epochs", it),
                R.vestim(f"vestim_scan_f32_{k}", "scan", "--epochs", it, "--precision", "f32"))

    v = [both(0)]
    sp = R.peer_part("scipy_scan", "scipy-scan", "--scan-maxiter", it)
    v.append(both(1))
    tb = None
    if a.torch:
        tb = R.peer_part("torch_scan", "torch-scan", "--scan-maxiter", it)
        v.append(both(2))
    md.append(f"\n### The 60-network scan (I=2, H=1..60, {it} iterations; vestim engines {v[0][0]['engine']} and "
              f"{v[0][1]['engine']}, min_grad 0, all networks in one process; vestim's time: mean of the runs "
              "next to each peer)\n")
    md.append("| peer | peer wall | vestim | vestim wall | ratio | vestim's final loss <= peer's | "
              "median vestim / peer loss |")
    md.append("|---|---|---|---|---|---|---|")
    rows = []
    scipy_losses = {int(h): r["loss"] for h, r in sp["per_H"].items()}
    peers = [("scipy BFGS, 2 processes", sp["wall"], scipy_losses, v[:2])]
    if tb:
        for dn in ("float32", "float64"):
            t = tb["scan"][dn]
            peers.append((f"torch batched BFGS {dn}", t["wall"],
                          {h: t["per_H_loss"][k] for k, h in enumerate(range(1, 61))}, v[1:3]))
    for name, wall, theirs, near in peers:
        for p, prec in ((0, "f64"), (1, "f32")):
            vw = statistics.mean(r[p]["median_wall"] for r in near)
            b, n, mq = losses_vs(near[-1][p]["per_H"], theirs)
            rows.append({"peer": name, "vestim": prec, "peer_wall": wall, "vestim_wall": vw,
                         "ratio": ratio(wall, vw), "vestim_better_or_equal": b, "networks": n,
                         "median_loss_ratio": mq})
    for r in rows:
        md.append(f"| {r['peer']} | {fmt_t(r['peer_wall'])} | {r['vestim']} | {fmt_t(r['vestim_wall'])} | "
                  f"{fx(r['ratio'])} | {r['vestim_better_or_equal']}/{r['networks']} | {r['median_loss_ratio']:.3g} |")
    if not tb:
        md.append("\n(torch: not installed in the peers' python; its batched BFGS left out)")
    md.append("\nTargets (issue 19): at least 10x scipy on 2 processes and 10x the better of torch's f32 and "
              "f64, with final losses at least as good network by network (median ratio <= 1).")
    res["scan"] = {"rows": rows, "vestim_runs": [{prec: {k: r[p][k] for k in ("median_wall", "cpu", "gflops", "rounds")}
                                                  for p, prec in ((0, "f64"), (1, "f32"))} for r in v]}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--peers", default=os.environ.get("PEERS", os.path.join(ROOT, "..", "shared", "peers")))
    default_py = os.environ.get("PEERS_PYTHON") or (
        "/tmp/peers-venv/bin/python" if os.path.exists("/tmp/peers-venv/bin/python") else "python3")
    ap.add_argument("--python", default=default_py, help="python with numpy, scipy, threadpoolctl (torch)")
    ap.add_argument("--only", default="gradient,single,scan")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "peer-ratios"))
    ap.add_argument("--vestim", help="a built peer_bench (skips the build)")
    ap.add_argument("--no-torch", action="store_true", help="leave torch out even if installed")
    # internal: one peer measurement through the peers' own functions
    ap.add_argument("--peer-part", help=argparse.SUPPRESS)
    ap.add_argument("--json", help=argparse.SUPPRESS)
    ap.add_argument("--rounds", type=int, default=7, help=argparse.SUPPRESS)
    ap.add_argument("--min-time", type=float, default=0.2, help=argparse.SUPPRESS)
    ap.add_argument("--scan-maxiter", type=int, default=500, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.peer_part:
        return peer_part(a)
    parts = [p for p in a.only.split(",") if p]
    bad = set(parts) - {"gradient", "single", "scan"}
    if bad:
        sys.exit(f"error: --only {a.only}: unknown part(s) {sorted(bad)}; use gradient, single, scan")
    a.peers = os.path.abspath(a.peers)
    if not os.path.isfile(os.path.join(a.peers, "common.py")):
        sys.exit(f"error: no common.py in {a.peers}; pass --peers or set PEERS")
    a.out = os.path.join(os.path.abspath(a.out), time.strftime("%Y%m%d-%H%M%S"))
    os.makedirs(a.out, exist_ok=True)
    a.torch = (not a.no_torch) and subprocess.run([a.python, "-c", "import torch"],
                                                  stderr=subprocess.DEVNULL).returncode == 0
    a.vestim = build(a)
    R = Runner(a)
    problem = os.path.join(a.out, "peers-problem")
    R.run("peers_problem", [a.python, os.path.join(ROOT, "scripts", "peers_problem.py"), "--peers", a.peers,
                            "--out", problem, "--require-peers"])
    os.environ["VESTIM_PEERS_PROBLEM"] = problem
    model, isa = cpu_model()
    load0 = loadavg()
    env = subprocess.run([a.python, "-c", f"import sys; sys.path.insert(0, {a.peers!r}); import common; "
                          "print(common.env_summary())"], stdout=subprocess.PIPE, text=True).stdout.strip()
    res = {"cpu": model, "isa": isa, "cores": os.cpu_count(), "quick": a.quick, "peers": a.peers,
           "peers_env": env, "torch": a.torch, "started": time.strftime("%Y-%m-%d %H:%M:%S %Z")}
    md = [f"## vestim against the peers on {model} ({isa}, {os.cpu_count()} cores)\n",
          f"`python3 scripts/peer_ratios.py {' '.join(sys.argv[1:])}`, {res['started']}; "
          f"load average at the start {load0}{'; --quick' if a.quick else ''}. Peers: {env}. "
          f"The peers' problem (their data and starts), losses 0.5 mean r^2."]
    for p in parts:
        {"gradient": gradient_part, "single": single_part, "scan": scan_part}[p](a, R, res, md)
    res["runs"] = R.log
    res["load_end"] = loadavg()
    md.append(f"\nLoad average at the end {res['load_end']}; every program's output is in {a.out}.")
    text = "\n".join(md) + "\n"
    with open(os.path.join(a.out, "ratios.md"), "w") as f:
        f.write(text)
    with open(os.path.join(a.out, "ratios.json"), "w") as f:
        json.dump(res, f, indent=1)
    print(text)


if __name__ == "__main__":
    sys.exit(main())
