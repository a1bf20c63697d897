#!/usr/bin/env python3
"""Independent reference for the WTW Go1 actuator network: reads the TorchScript archive
(`wtw_actuator_net_unitree_go1.pt`) with Python's zipfile + pickle (no torch, no Rust), evaluates
the network in float64 numpy on fixed inputs, and writes `actuator_net_vectors.json`, which
`core/tests/reference_vectors.rs` compares the core's ActuatorNet against.

    python3 tests/data/go1/actuator_net_reference.py   # rewrites actuator_net_vectors.json

Nothing here shares code with the Rust TorchScript reader (core/src/weights/torchscript.rs).
"""
import json, os, pickle, zipfile
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ARCHIVE = os.path.join(HERE, "wtw_actuator_net_unitree_go1.pt")


class Obj:
    """Any TorchScript module class: keeps the pickled state."""
    def __init__(self, *a, **k):
        self.state = None
    def __setstate__(self, state):
        self.state = state


def rebuild_tensor(storage, offset, size, stride, *rest):
    n = int(np.prod(size)) if size else 1
    flat = storage[offset:]
    return np.lib.stride_tricks.as_strided(flat, shape=size, strides=[s * 4 for s in stride]).copy() if n else np.zeros(size)


class Unpickler(pickle.Unpickler):
    def __init__(self, f, archive, root):
        super().__init__(f)
        self.archive, self.root = archive, root

    def find_class(self, module, name):
        if (module, name) == ("torch._utils", "_rebuild_tensor_v2"):
            return rebuild_tensor
        if module == "torch" and name.endswith("Storage"):
            return name
        if module == "collections" and name == "OrderedDict":
            import collections
            return collections.OrderedDict
        return type(name, (Obj,), {})

    def persistent_load(self, pid):
        kind, storage_type, key, location, numel = pid
        assert kind == "storage" and storage_type == "FloatStorage", pid
        raw = self.archive.read(f"{self.root}/data/{key}")
        return np.frombuffer(raw, dtype="<f4")


def load():
    z = zipfile.ZipFile(ARCHIVE)
    root = z.namelist()[0].split("/")[0]
    with z.open(f"{root}/data.pkl") as f:
        top = Unpickler(f, z, root).load()
    return top


def layers(top):
    """(weight, bias, activation after it) per Linear, in Sequential order."""
    seq = top.state
    # The Sequential is the only child module; its children are named "0".."4".
    if isinstance(seq, dict) and not any(k.isdigit() for k in seq):
        seq = next(v.state for v in seq.values() if isinstance(v, Obj))
    out = []
    for k in sorted((k for k in seq if k.isdigit()), key=int):
        m = seq[k].state
        if "weight" in m:
            out.append([m["weight"].astype(np.float64), m["bias"].astype(np.float64), None])
        else:
            out[-1][2] = m["act"]
    return out


def forward(net, x):
    for w, b, act in net:
        x = w @ x + b
        if act == "softsign":
            x = x / (1.0 + np.abs(x))
        elif act is not None:
            raise SystemExit(f"activation {act!r} not implemented here")
    return x


def main():
    net = layers(load())
    rng = np.random.default_rng(20221215)
    # [e_t, e_t-1, e_t-2, v_t, v_t-1, v_t-2] with e = q - q_des [rad], v = qd [rad/s]: a zero
    # input, a push-back pair, and random cases spanning what a walking Go1 sees.
    cases = [[0.0] * 6, [0.1, 0.1, 0.1, 0, 0, 0], [-0.1, -0.1, -0.1, 0, 0, 0]]
    for _ in range(29):
        e = rng.uniform(-0.5, 0.5, 3)
        v = rng.uniform(-15.0, 15.0, 3)
        cases.append(list(np.concatenate([e, v])))
    # Inputs are stored as f32 values (what the Rust side feeds), evaluated in f64.
    cases = [[float(np.float32(c)) for c in case] for case in cases]
    vectors = [{"input": c, "torque_f64": float(forward(net, np.array(c))[0])} for c in cases]
    doc = {
        "source": "tests/data/go1/wtw_actuator_net_unitree_go1.pt",
        "generator": "tests/data/go1/actuator_net_reference.py (zipfile + pickle + numpy, float64)",
        "activations": [a for _, _, a in net],
        "shapes": [list(w.shape) for w, _, _ in net],
        "cases": vectors,
    }
    with open(os.path.join(HERE, "actuator_net_vectors.json"), "w") as f:
        json.dump(doc, f, indent=1)
    print(f"{len(vectors)} cases; activations {doc['activations']}; shapes {doc['shapes']}")


if __name__ == "__main__":
    main()
