#!/usr/bin/env bash
# Copies a training run's resumable state and small artifacts into a policy folder for commit
# (the campaign ledger: docs/training.md): checkpoint/ (with envs.bin), checkpoint.json,
# config.json, policy.wtwb, curves.png, and log.csv thinned to every 5th iteration (a resumed
# run's repeated iterations keep their last row; the final iteration is always kept).
#
#   bash scripts/campaign-snapshot.sh OUT_DIR POLICY_DIR [LOG_NAME]
set -euo pipefail
out=$1 dest=$2 log=${3:-log.csv}
mkdir -p "$dest"
rm -rf "$dest/checkpoint"
cp -r "$out/checkpoint" "$dest/checkpoint"
cp "$out/checkpoint.json" "$out/config.json" "$out/policy.wtwb" "$dest/"
[ -f "$out/curves.png" ] && cp "$out/curves.png" "$dest/"
python3 - "$out/log.csv" "$dest/$log" <<'P'
import sys
src, dst = sys.argv[1], sys.argv[2]
lines = open(src).read().splitlines()
header, rows = lines[0], lines[1:]
last = {}
for r in rows:
    last[int(float(r.split(",")[0]))] = r
its = sorted(last)
keep = [i for i in its if i % 5 == 0 or i == 1 or i == its[-1]]
with open(dst, "w") as f:
    f.write(header + "\n")
    for i in keep:
        f.write(last[i] + "\n")
print(f"{dst}: {len(keep)} of {len(its)} iterations")
P
