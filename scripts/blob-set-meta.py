#!/usr/bin/env python3
"""Adds (or replaces) the meta tensors of a WTWB policy blob.

    python3 scripts/blob-set-meta.py policy.wtwb --delay-s 0.02 --actuator pd
    python3 scripts/blob-set-meta.py policy.wtwb --inference symmetrized

The training condition (`--delay-s` with `--actuator`) is written by the trainer itself
(sim-harness/src/train/mod.rs, `export_policy`); this is for blobs exported before it did.
`--inference` says how the file is to be run: `symmetrized` marks it `meta.inference` = 1, so
`wtw-sim`, `wtw-go1`, the C ABI and the firmware run it mirror-symmetrized without a flag
(core/src/symmetry.rs, `Inference`); `as-trained` writes 0. Written from the format table in
core/src/weights/blob.rs, with no code shared with the Rust writer (scripts/wtwb.py), so the
Rust reader accepting its output is a check too.
"""
import argparse, struct

from wtwb import read, write

CONDITION = {"meta.train_action_delay_s", "meta.train_actuator"}
INFERENCE = "meta.inference"

def f32(v):
    return struct.pack("<f", v)

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("blob")
    ap.add_argument("--delay-s", type=float)
    ap.add_argument("--actuator", choices=["pd", "net"])
    ap.add_argument("--inference", choices=["as-trained", "symmetrized"])
    a = ap.parse_args()
    if (a.delay_s is None) != (a.actuator is None):
        ap.error("--delay-s and --actuator come together")
    if a.delay_s is None and a.inference is None:
        ap.error("nothing to set: give --delay-s with --actuator, and/or --inference")
    drop = (CONDITION if a.delay_s is not None else set()) | ({INFERENCE} if a.inference else set())
    tensors = [t for t in read(a.blob) if t[0] not in drop]
    said = []
    if a.delay_s is not None:
        tensors.append(("meta.train_action_delay_s", 0, (1,), f32(a.delay_s)))
        tensors.append(("meta.train_actuator", 0, (1,), f32(0.0 if a.actuator == "pd" else 1.0)))
        said.append(f"trained at {a.delay_s * 1e3:.0f} ms, actuator {a.actuator}")
    if a.inference:
        tensors.append((INFERENCE, 0, (1,), f32(1.0 if a.inference == "symmetrized" else 0.0)))
        said.append(f"runs {a.inference}")
    write(a.blob, tensors)
    print(f"{a.blob}: {len(tensors)} tensors, {', '.join(said)}")

if __name__ == "__main__":
    main()
