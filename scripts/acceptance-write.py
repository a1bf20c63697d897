"""Writes a policy folder's acceptance.json from `scripts/acceptance-measure.sh` output (stdin):
bands from each measured value with a margin — mean vx ± 0.12 m/s, r_cf floor 0.04 below the
measurement, step-frequency tolerance the measured error + 3 points (at least 5 %), and for a run
with a yaw-rate command its yaw rate ± 0.15 rad/s; a zero-command run (vx 0, yaw 0) has its yaw
rate held within ± 0.05 rad/s of the measurement (issue 12's drift goal as the margin), so a
default that starts to turn on the spot fails CI.

    bash scripts/acceptance-measure.sh P.wtwb | python3 scripts/acceptance-write.py FOLDER "ABOUT"
"""
import json, math, re, sys, datetime

folder, about = sys.argv[1], sys.argv[2]
runs = []
for line in sys.stdin:
    m = re.match(r"(\w+) vx (-?[\d.]+) yaw (-?[\d.]+) ([\d.]+) Hz: survival ([\d.]+), vx (-?[\d.]+), "
                 r"yaw rate (-?[\d.]+), ([\d.]+) Hz, r_cf ([\d.]+)", line)
    if not m:
        continue
    gait, vx, yaw, f, surv, mvx, myaw, hz, rcf = m.groups()
    vx, yaw, f, mvx, myaw, hz, rcf = map(float, (vx, yaw, f, mvx, myaw, hz, rcf))
    if float(surv) < 1.0:
        sys.exit(f"{line.strip()}: the robot fell; not an acceptance run")
    err = abs(hz - f) / f
    run = {
        "gait": gait, "vx": vx, "freq": f,
        "mean_vx": [round(mvx - 0.12, 2), round(mvx + 0.12, 2)],
        "r_cf_min": math.floor((rcf - 0.04) * 100) / 100,
        "step_hz_tolerance": max(0.05, math.ceil((err + 0.03) * 100) / 100),
        "measured": f"vx {mvx:.3f}, {hz:.2f} Hz, r_cf {rcf:.3f}",
    }
    if yaw != 0.0:
        # A turning run: its yaw rate within ±0.15 rad/s of the measurement.
        run["yaw"] = yaw
        run["yaw_rate"] = [round(myaw - 0.15, 2), round(myaw + 0.15, 2)]
        run["measured"] += f", yaw rate {myaw:.3f}"
    elif vx == 0.0:
        # Standing still on command: the zero-command drift, ±0.05 rad/s of the measurement.
        run["yaw_rate"] = [round(myaw - 0.05, 3), round(myaw + 0.05, 3)]
        run["measured"] += f", yaw rate {myaw:.3f}"
    runs.append(run)
# The gait-switching scenarios a folder lists are kept: they are chosen by hand, not measured here.
try:
    previous = json.load(open(f"{folder}/acceptance.json"))
except FileNotFoundError:
    previous = {}
scenarios = previous.get("scenarios", [])
seeds = previous.get("scenario_seeds", [0])
if scenarios:
    about += (f" The scenarios listed ({', '.join(scenarios)}) must run to their end without a "
              f"fall, seed{'s' if len(seeds) > 1 else ''} {', '.join(map(str, seeds))}, at the "
              "training condition.")
doc = {
    "about": about + f" Bands set from the values measured on {datetime.date.today()} (in 'measured') "
             "by scripts/acceptance-measure.sh | scripts/acceptance-write.py.",
    "seconds": 10.0,
    "runs": runs,
}
with open(f"{folder}/acceptance.json", "w") as out:
    out.write("{\n")
    out.write(f'  "about": {json.dumps(doc["about"], ensure_ascii=False)},\n')
    out.write('  "seconds": 10.0,\n  "runs": [\n')
    out.write(",\n".join("    " + json.dumps(r) for r in runs))
    out.write("\n  ]")
    if scenarios:
        out.write(f',\n  "scenarios": {json.dumps(scenarios)}')
        if seeds != [0]:
            out.write(f',\n  "scenario_seeds": {json.dumps(seeds)}')
    out.write("\n}\n")
