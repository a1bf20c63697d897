#!/usr/bin/env python3
"""Averages the weights of several exports of one training run into one WTWB blob (checkpoint
averaging, as Polyak averaging does online): neighbouring exports of a campaign leg swing between
falling and not (docs/training.md, legs K9-K13), and a mean of them may sit between their noises.

    python3 scripts/average-exports.py OUT.wtwb A.wtwb B.wtwb [C.wtwb ...]

Every input must hold the same tensors (names, dtypes, shapes): exports of one network. Each f32
tensor of the output is the element-wise mean; the `meta.*` tensors (the training condition, and
`meta.inference` where marked) must agree and are copied. Reads and writes with scripts/wtwb.py.
"""
import struct, sys

import wtwb


def main():
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    out, paths = sys.argv[1], sys.argv[2:]
    inputs = [wtwb.read(p) for p in paths]
    first = inputs[0]
    for p, tensors in zip(paths[1:], inputs[1:]):
        if [(n, d, tuple(s)) for n, d, s, _ in tensors] != [(n, d, tuple(s)) for n, d, s, _ in first]:
            sys.exit(f"{p}: not the same tensors as {paths[0]}")
    averaged = []
    for i, (name, dtype, dims, payload) in enumerate(first):
        if name.startswith("meta."):
            if any(t[i][3] != payload for t in inputs):
                sys.exit(f"{name} differs between the inputs: exports of different conditions")
            averaged.append((name, dtype, dims, payload))
            continue
        if dtype != wtwb.F32:
            sys.exit(f"{name}: dtype {dtype}, only f32 tensors can be averaged")
        count = len(payload) // 4
        sums = [0.0] * count
        for t in inputs:
            for k, v in enumerate(struct.unpack(f"<{count}f", t[i][3])):
                sums[k] += v
        averaged.append((name, dtype, dims, struct.pack(f"<{count}f", *(s / len(inputs) for s in sums))))
    wtwb.write(out, averaged)
    print(f"{out}: the mean of {len(paths)} exports, {len(averaged)} tensors")


if __name__ == "__main__":
    main()
