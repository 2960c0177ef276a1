#!/usr/bin/python3
"""Compare synchronization maps of `vibro syncmap -o` computed at different time steps
(docs/sync.md): for each step against a reference step (default the finest), the largest and
the mean |delta c| and |delta s| over the points both have, the points where either differs by
more than 0.05, and where c_period differs at points with c > 0.5.

  /usr/bin/python3 tools/sync_map_compare.py [--ref D] [--csv OUT.csv] MAP...

A MAP is an .h5 file of `vibro syncmap -o` or a CSV written by --csv (docs/data/); the points
of several inputs at one step (dem.dt_per_tc) and grain count are joined into one map, so a map
computed in parts compares as a whole. --csv writes every input point, one row per step and
point, so that the table can be redrawn from the CSV alone.
"""
import sys

import numpy as np

COLS = ("A", "h", "s", "c", "c_period", "jitter")


def read_h5(path):
    import h5py

    with h5py.File(path, "r") as f:
        t = f["/tables/syncmap"]
        key = (float(t.attrs["dem.dt_per_tc"]), int(t.attrs["grains"]))
        rows = list(zip(*(np.asarray(t[k]) for k in COLS)))
    return {key: rows}


def read_csv(path):
    out = {}
    names = None
    for line in open(path):
        if line.startswith("#"):
            continue
        w = line.strip().split(",")
        if names is None:
            names = w
            continue
        r = dict(zip(names, w))
        key = (float(r["dt_per_tc"]), int(r["grains"]))
        out.setdefault(key, []).append(tuple(float(r[k]) for k in COLS))
    return out


def main():
    args = sys.argv[1:]
    ref, csv = None, None
    while args and args[0].startswith("--"):
        if args[0] == "--ref":
            ref, args = float(args[1]), args[2:]
        elif args[0] == "--csv":
            csv, args = args[1], args[2:]
        else:
            sys.exit(__doc__)
    if not args:
        sys.exit(__doc__)
    maps = {}
    for p in args:
        for key, rows in (read_csv(p) if p.endswith(".csv") else read_h5(p)).items():
            m = maps.setdefault(key, {})
            for r in rows:
                m[(round(r[0], 9), round(r[1], 9))] = r
    if csv:
        with open(csv, "w") as out:
            out.write("# vibro syncmap (isolated grains, default steel; tools/sync_map_compare.py --csv from %s)\n" %
                      " ".join(args))
            out.write("dt_per_tc,grains,A,h,s,c,c_period,jitter\n")
            for (d, g), m in sorted(maps.items()):
                for k in sorted(m):
                    A, h, s, c, per, jit = m[k]
                    out.write("%g,%d,%.6g,%.6g,%.6g,%.6g,%d,%.3g\n" % (d, g, A, h, s, c, per, jit))
    keys = sorted(maps)
    rkey = max(keys) if ref is None else min((k for k in keys if k[0] == ref), default=None)
    if rkey is None:
        sys.exit("sync_map_compare.py: no map at dem.dt_per_tc = %g" % ref)
    refm = maps[rkey]
    print("| step | grains | points | max abs dc | mean abs dc | max abs ds | mean abs ds | points off by > 0.05 | c_period differs (c > 0.5) | largest jitter (sigma) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for key in keys:
        m = maps[key]
        pts = sorted(set(m) & set(refm))
        if not pts:
            continue
        a = np.array([m[k] for k in pts], float)
        b = np.array([refm[k] for k in pts], float)
        dc = np.abs(a[:, 3] - b[:, 3])
        ds = np.abs(a[:, 2] - b[:, 2])
        off = np.where((dc > 0.05) | (ds > 0.05))[0]
        big = (a[:, 3] > 0.5) & (b[:, 3] > 0.5)
        pdiff = np.where(big & (a[:, 4] != b[:, 4]))[0]
        jit = np.nanmax(a[:, 5]) if np.any(np.isfinite(a[:, 5])) else float("nan")
        offs = ", ".join("(%.3g, %.3g): c %.3f vs %.3f, s %.3f vs %.3f" % (a[k, 0], a[k, 1], a[k, 3], b[k, 3], a[k, 2], b[k, 2]) for k in off)
        pd = ", ".join("(%.3g, %.3g)" % (a[k, 0], a[k, 1]) for k in pdiff)
        print("| t_c/%g | %d | %d | %.3f | %.4f | %.3f | %.4f | %d %s | %d %s | %.2g |" % (
            key[0], key[1], len(pts), dc.max(), dc.mean(), ds.max(), ds.mean(), len(off),
            "(" + offs + ")" if offs else "", len(pdiff), "(" + pd + ")" if pd else "", jit))


if __name__ == "__main__":
    main()
