#!/usr/bin/env python3
"""How strongly each command reaches a policy: per command, the norm of the first-layer weights
that read it, summed over the history frames (a command is constant across the history, so the
frame-summed column is what it adds to the first layer), times the command's observation scale
and its span (the change a full sweep of the command makes there), for the body and the
adaptation module.

    python3 scripts/command-columns.py policies/go1-gaits-k12/policy.wtwb out/cand/k14-*.wtwb

A command the policy was never trained on stays at its initialisation (~0.7); footswing,
observed ×0.15, needs a far larger column than frequency for the same effect
(docs/training.md, "Footswing's learning-rate gain"). Reads blobs with scripts/wtwb.py.
"""
import os, struct, sys

import wtwb

FRAME_LEN, COMMANDS = 70, 3
# (name, index in the command vector, observation scale, the span the eval sweeps)
SHOWN = [("vx", 0, 2.0, 1.0), ("yaw", 2, 0.25, 2.0), ("height", 3, 2.0, 0.25),
         ("frequency", 4, 1.0, 2.0), ("footswing", 9, 0.15, 0.16), ("pitch", 10, 0.3, 0.8),
         ("stance width", 12, 1.0, 0.15)]


def column_norms(path, tensor):
    t = {name: (dims, payload) for name, _, dims, payload in wtwb.read(path)}
    (rows, cols), payload = t[tensor]
    w = struct.unpack(f"<{rows * cols}f", payload[:4 * rows * cols])
    frames = cols // FRAME_LEN
    out = []
    for _, k, scale, span in SHOWN:
        c = COMMANDS + k
        summed = [sum(w[r * cols + f * FRAME_LEN + c] for f in range(frames)) for r in range(rows)]
        norm = sum(x * x for x in summed) ** 0.5
        out.append((norm, norm * scale * span))
    return out


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    names = " | ".join(n for n, *_ in SHOWN)
    print(f"| policy | net | {names} |")
    print("|---|---|" + "---:|" * len(SHOWN))
    for path in sys.argv[1:]:
        for net, tensor in (("body", "body.0.weight"), ("adaptation", "adaptation.0.weight")):
            cells = " | ".join(f"{n:.1f} ({e:.1f})" for n, e in column_norms(path, tensor))
            print(f"| {os.path.basename(path)} | {net} | {cells} |")


if __name__ == "__main__":
    main()
