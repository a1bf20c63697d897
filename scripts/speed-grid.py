#!/usr/bin/env python3
"""Each gait's falls over a grid of forward-speed commands, conditions and seeds.

    python3 scripts/speed-grid.py POLICY [wtw-sim run flags, e.g. --symmetrize]

One `wtw-sim run --policy POLICY --scenario GAIT --vx V --seconds SECS --seed S --json` per cell,
two at a time; prints per (condition, gait, vx) the falls out of the seeds and each run's
survival / mean vx. Environment: GAITS (default "trot pronk pace bound"), VXS ("-1.0 1.0 1.25
1.5 2.0 3.5"), CONDS ("train pd d40": the policy's training condition, PD, 40 ms action delay;
also d20, 20 ms),
SEEDS ("0 1 2 3 4 5"), SECS (10). docs/training.md ("Leg K29") quotes its counts for the default
and K28's 750; scripts/rank-exports.sh runs a smaller grid per export.
"""
import json, os, subprocess, sys
from concurrent.futures import ThreadPoolExecutor

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
SIM = os.path.join(ROOT, "target", "release", "wtw-sim")
CONDITIONS = {"train": [], "pd": ["--actuator", "pd"], "d40": ["--action-delay-ms", "40"],
              "d20": ["--action-delay-ms", "20"]}

def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    policy, flags = sys.argv[1], sys.argv[2:]
    if policy not in ("default", "zero"):
        policy = os.path.abspath(policy)  # the runs start in the repository root
    env = lambda k, d: os.environ.get(k, d).split()
    gaits, vxs = env("GAITS", "trot pronk pace bound"), env("VXS", "-1.0 1.0 1.25 1.5 2.0 3.5")
    conds, seeds = env("CONDS", "train pd d40"), env("SEEDS", "0 1 2 3 4 5")
    secs = os.environ.get("SECS", "10")
    cells = [(c, g, v, s) for c in conds for g in gaits for v in vxs for s in seeds]

    def run(cell):
        c, g, v, s = cell
        out = subprocess.run([SIM, "run", "--policy", policy, *flags, *CONDITIONS[c], "--scenario", g,
                              "--vx", v, "--seconds", secs, "--seed", s, "--json"],
                             capture_output=True, text=True, cwd=ROOT)
        if out.returncode != 0:
            return cell, f"wtw-sim run failed on {cell}: {out.stderr.strip()}"
        return cell, json.loads(out.stdout.strip().splitlines()[-1])

    grid = {}
    with ThreadPoolExecutor(2) as pool:
        for (c, g, v, _), d in pool.map(run, cells):
            if isinstance(d, str):
                pool.shutdown(wait=False, cancel_futures=True)
                sys.exit(d)
            grid.setdefault((c, g, v), []).append(d)
    total = 0
    for (c, g, v), runs in grid.items():
        falls = sum(d["survival"] < 1.0 for d in runs)
        total += falls
        print(c, g, v, f"falls {falls}/{len(runs)}",
              " ".join(f"{d['survival']:.2f}/{d['mean_vx']:.2f}" for d in runs))
    print(f"falls in all: {total} of {len(cells)}")

if __name__ == "__main__":
    main()
