#!/usr/bin/env bash
# Criterion benches of the control tick, bracketed by the ONNX Runtime / numpy peer on the same
# shapes (peer_step.py from the project's reference material), and the ratios between them.
#   PEER_STEP   path to peer_step.py (default ../shared/bench/peer_step.py)
#   PEER_MODELS its --models folder (default: beside it, ../models)
set -euo pipefail
cd "$(dirname "$0")/.."
peer=${PEER_STEP:-../shared/bench/peer_step.py}
models=${PEER_MODELS:-$(dirname "$peer")/../models}
have_peer=1
if [ ! -f "$peer" ] || ! python3 -c 'import numpy, onnxruntime' 2>/dev/null; then
  echo "bench-vs-peer: no peer (need $peer and 'pip install numpy onnxruntime'); benches only"; have_peer=0
fi
echo "load: $(uptime)"
[ $have_peer = 1 ] && python3 "$peer" --models "$models" | tail -1 > target/peer-before.json
cargo bench -p wtw-benches --bench control_step 2>&1 | grep -E "time:|kernel|streamed"
[ $have_peer = 1 ] && python3 "$peer" --models "$models" | tail -1 > target/peer-after.json
echo "load: $(uptime)"
python3 - <<'PY'
import json, os
def median(path):
    return json.load(open(path))["median"]["point_estimate"] / 1000.0
c = "target/criterion"
ids = ["control_step/f32", "control_step/f16", "control_step/int8", "control_step/f32_2threads",
       "adaptation/f32", "body/f32", "weight_stream_floor"]
ours = {k: median(f"{c}/{k}/new/estimates.json") for k in ids if os.path.exists(f"{c}/{k}/new/estimates.json")}
print("\n| benchmark | median µs |\n|---|---|")
for k, v in ours.items():
    print(f"| {k} | {v:.1f} |")
full = ours["adaptation/f32"] + ours["body/f32"]
print(f"\ncontrol_step / weight_stream_floor = {ours['control_step/f32'] / ours['weight_stream_floor']:.2f}")
if os.path.exists("target/peer-before.json"):
    b, a = (json.load(open(f"target/peer-{w}.json")) for w in ("before", "after"))
    ort = (b["ort_full_us"] + a["ort_full_us"]) / 2
    npy = (b["numpy_full_us"] + a["numpy_full_us"]) / 2
    oad = (b["ort_adapt_us"] + a["ort_adapt_us"]) / 2
    drift = abs(b["ort_full_us"] - a["ort_full_us"]) / ort
    print(f"peer ORT full {b['ort_full_us']:.1f} / {a['ort_full_us']:.1f} µs (drift {100*drift:.0f} %), numpy {npy:.1f} µs, ORT adaptation {oad:.1f} µs")
    for k in [i for i in ids if i.startswith("control_step/") and i in ours]:
        print(f"{k} / ORT full = {ours[k] / ort:.2f}  (ORT is {ort / ours[k]:.2f}x slower)")
    print(f"(adaptation + body) / ORT full = {full / ort:.2f}")
    print(f"control_step / numpy full = {ours['control_step/f32'] / npy:.2f}")
    print(f"adaptation / ORT adaptation = {ours['adaptation/f32'] / oad:.2f}")
    if drift > 0.10:
        print("WARNING: the peer moved by more than 10 % between runs: the machine was busy; repeat")
PY
