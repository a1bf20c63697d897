#!/usr/bin/env python3
"""Adds (or replaces) the training-condition meta tensors of a WTWB policy blob.

    python3 scripts/blob-set-meta.py policy.wtwb --delay-s 0.02 --actuator pd

The trainer writes these itself (sim-harness/src/train/mod.rs, `export_policy`); this is for
blobs exported before it did. Written from the format table in core/src/weights/blob.rs, with
no code shared with the Rust writer (scripts/wtwb.py), so the Rust reader accepting its output is
a check too.
"""
import argparse, struct

from wtwb import read, write

META = {"meta.train_action_delay_s", "meta.train_actuator"}

def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("blob")
    ap.add_argument("--delay-s", type=float, required=True)
    ap.add_argument("--actuator", choices=["pd", "net"], required=True)
    a = ap.parse_args()
    tensors = [t for t in read(a.blob) if t[0] not in META]
    tensors.append(("meta.train_action_delay_s", 0, (1,), struct.pack("<f", a.delay_s)))
    tensors.append(("meta.train_actuator", 0, (1,), struct.pack("<f", 0.0 if a.actuator == "pd" else 1.0)))
    write(a.blob, tensors)
    print(f"{a.blob}: {len(tensors)} tensors, trained at {a.delay_s * 1e3:.0f} ms, actuator {a.actuator}")

if __name__ == "__main__":
    main()
