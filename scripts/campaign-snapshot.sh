#!/usr/bin/env bash
# Copies a training run's resumable state and small artifacts into a policy folder for commit
# (the campaign ledger: docs/training.md): checkpoint/ (with envs.bin), checkpoint.json,
# config.json, policy.wtwb, curves.png, and log.csv thinned to every 5th iteration (a resumed
# run's repeated iterations keep their last row; the final iteration is always kept).
#
#   bash scripts/campaign-snapshot.sh OUT_DIR POLICY_DIR [LOG_NAME]
#   TEACHER=1 bash scripts/campaign-snapshot.sh OUT_DIR policies/go1-teachers/GAIT
# With TEACHER=1 only what a kickstart teacher needs is kept: checkpoint/param.wtwb, not the
# optimiser states or envs.bin (not resumable), and no curves.png.
set -euo pipefail
out=$1 dest=$2 log=${3:-log.csv}
mkdir -p "$dest"
rm -rf "$dest/checkpoint"
cp -r "$out/checkpoint" "$dest/checkpoint"
cp "$out/checkpoint.json" "$out/config.json" "$out/policy.wtwb" "$dest/"
# curves.png is drawn again from the copied log (under today's gait names) where the binary is
# built, else copied as the run drew it.
sim=$(dirname "$0")/../target/release/wtw-sim
if [ -f "$out/curves.png" ] && [ ! -x "$sim" ]; then
  cp "$out/curves.png" "$dest/"
fi
python3 - "$out/log.csv" "$dest/$log" <<'P'
import sys
src, dst = sys.argv[1], sys.argv[2]
lines = open(src).read().splitlines()
header, rows = lines[0], lines[1:]
# A log written before the gait categories were named by their gait carries the reference's
# labels (its "pace" column before "bound"): relabel, as `--resume` does.
cols = header.split(",")
if "coverage_pace" in cols and ("coverage_bound" not in cols
                               or cols.index("coverage_pace") < cols.index("coverage_bound")):
    swap = {"pace": "bound", "bound": "pace"}
    cols = [c.rsplit("_", 1)[0] + "_" + swap[c.rsplit("_", 1)[1]]
            if c.rsplit("_", 1)[-1] in swap and c.startswith(("coverage_", "reach_vx_", "score_"))
            else c for c in cols]
    header = ",".join(cols)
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
if [ -f "$out/curves.png" ] && [ -x "$sim" ]; then
  "$sim" curves --log "$dest/$log" --out "$dest/curves.png"
fi
if [ "${TEACHER:-0}" = 1 ]; then
  find "$dest/checkpoint" -type f ! -name param.wtwb -delete
  rm -f "$dest/curves.png"
fi
