"""The WTWB policy blob, read and written in Python for the scripts (blob-set-meta.py,
average-exports.py, command-columns.py).

    from wtwb import read, write   # [(name, dtype, dims, payload bytes)], in file order

Written from the format table in core/src/weights/blob.rs, with no code shared with the Rust
writer, so the Rust reader accepting its output is a check too
(sim-harness/tests/blob_scripts.rs).
"""
import struct, zlib

F32 = 0  # the dtype code of an f32 tensor
HEADER, RECORD, NAME, ALIGN = 32, 80, 40, 64

def read(path):
    b = open(path, "rb").read()
    assert b[:4] == b"WTWB", "not a WTWB blob"
    version, n, data_off = struct.unpack_from("<HHI", b, 4)
    crc, length = struct.unpack_from("<IQ", b, 12)
    assert version == 1 and length == len(b)
    assert zlib.crc32(b[16:], zlib.crc32(b[:12])) == crc, "bad CRC"
    tensors = []
    for i in range(n):
        r = b[HEADER + RECORD * i: HEADER + RECORD * (i + 1)]
        name = r[:NAME].rstrip(b"\0").decode()
        dtype, rank = r[40], r[41]
        dims = struct.unpack_from("<4I", r, 44)[:rank]
        off, nbytes = struct.unpack_from("<QQ", r, 60)
        tensors.append((name, dtype, dims, b[data_off + off: data_off + off + nbytes]))
    return tensors

def write(path, tensors):
    n = len(tensors)
    data_off = -(-(HEADER + RECORD * n) // ALIGN) * ALIGN
    records, data = b"", b""
    for name, dtype, dims, payload in tensors:
        off = len(data)
        rec = name.encode().ljust(NAME, b"\0") + bytes([dtype, len(dims), 0, 0])
        rec += struct.pack("<4I", *(list(dims) + [0] * (4 - len(dims))))
        rec += struct.pack("<QQ", off, len(payload)) + b"\0" * 4
        records += rec
        data += payload + b"\0" * (-len(payload) % ALIGN)
    body = records.ljust(data_off - HEADER, b"\0") + data
    length = HEADER + len(body)
    head = b"WTWB" + struct.pack("<HHI", 1, n, data_off)
    tail = struct.pack("<Q", length) + b"\0" * 8 + body
    crc = zlib.crc32(tail, zlib.crc32(head))
    open(path, "wb").write(head + struct.pack("<I", crc) + tail)
