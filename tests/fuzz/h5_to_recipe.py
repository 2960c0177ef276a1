#!/usr/bin/python3
"""Turn an HDF5 file written by vibro into a fuzz recipe (format: h5recipe.h).

usage: h5_to_recipe.py FILE.h5 OUT [--flags N] [--only PREFIX]...
Only the objects under the given prefixes (default: all) are kept, with their attributes."""
import struct
import sys

import h5py
import numpy as np

TYPES = {np.dtype("<f8"): 0, np.dtype("<f4"): 1, np.dtype("<i8"): 2, np.dtype("<i4"): 3,
         np.dtype("u1"): 4, np.dtype("i1"): 5, np.dtype("<u8"): 6, np.dtype("<u2"): 9}


def strs(s):
    b = s.encode() if isinstance(s, str) else bytes(s)
    return struct.pack("<H", len(b)) + b


def record(op, value, path, name=None):
    """One record for a dataset (op 0) or attribute (op 1) holding value (numpy array/str)."""
    if isinstance(value, (str, bytes)) or (isinstance(value, np.ndarray) and value.dtype.kind in "OSU"):
        if isinstance(value, np.ndarray):
            flat = value.reshape(-1)
            s = flat[0] if flat.size else b""
            shape = value.shape
            fixed = value.dtype.kind == "S"
        else:
            s, shape, fixed = value, (), False
        data = s.encode() if isinstance(s, str) else bytes(s)
        code = 8 if fixed else 7
    else:
        value = np.asarray(value)
        code = TYPES.get(value.dtype.newbyteorder("<") if value.dtype.byteorder == ">" else value.dtype)
        if code is None:
            return b""
        shape = value.shape
        data = value.astype(value.dtype.newbyteorder("<")).tobytes()
    rank = len(shape)
    if rank > 3:
        return b""
    out = struct.pack("<BBBB", op, code, rank, 1 if op == 0 and len(data) >= 4096 else 0) + strs(path)
    if op == 1:
        out += strs(name)
    for d in shape:
        out += struct.pack("<I", d)
    return out + struct.pack("<I", len(data)) + data


def main():
    args = sys.argv[1:]
    src, dst = args[0], args[1]
    flags, only = 0, []
    i = 2
    while i < len(args):
        if args[i] == "--flags":
            flags = int(args[i + 1]); i += 2
        elif args[i] == "--only":
            only.append(args[i + 1]); i += 2
        else:
            sys.exit("unknown argument " + args[i])
    keep = lambda p: not only or any(p == o or p.startswith(o + "/") or o.startswith(p + "/") for o in only)
    out = bytearray([flags])
    with h5py.File(src, "r") as f:
        objs = []
        f.visititems(lambda name, obj: objs.append(("/" + name, obj)))
        for path, obj in [("/", f)] + objs:
            if not keep(path):
                continue
            if isinstance(obj, h5py.Dataset):
                v = obj[()]
                if obj.dtype.kind == "O" and obj.shape == ():
                    v = v if isinstance(v, (bytes, str)) else str(v)
                out += record(0, v, path)
            elif path != "/":
                out += struct.pack("<BBBB", 2, 0, 0, 0) + strs(path) + struct.pack("<I", 0)
            if only and not any(path == o or path.startswith(o + "/") for o in only):
                continue  # a parent of what is kept: its attributes are not
            for name, a in obj.attrs.items():
                if isinstance(a, str) or isinstance(a, bytes):
                    out += record(1, a, path, name)
                else:
                    out += record(1, np.asarray(a), path, name)
    open(dst, "wb").write(bytes(out))


main()
