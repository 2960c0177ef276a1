#!/usr/bin/python3
"""Compare synchronization maps of `vibro syncmap -o` computed at different time steps
(docs/sync.md): for each map against the last one (the finest step), the largest and the mean
|delta c| and |delta s| over the points, the points where either differs by more than 0.05, and
where c_period differs at points with c > 0.5.

  /usr/bin/python3 tools/sync_map_compare.py map_dt30.h5 map_dt60.h5 ... map_dt480.h5
"""
import sys

import h5py
import numpy as np


def read(path):
    with h5py.File(path, "r") as f:
        t = f["/tables/syncmap"]
        cols = {k: np.asarray(t[k]) for k in ("A", "h", "s", "c", "c_period", "jitter")}
        cols["dt_per_tc"] = float(t.attrs["dem.dt_per_tc"])
        cols["grains"] = int(t.attrs["grains"])
    return cols


def main():
    maps = [read(p) for p in sys.argv[1:]]
    ref = maps[-1]
    print("| step | grains | points | max abs dc | mean abs dc | max abs ds | mean abs ds | points off by > 0.05 | c_period differs (c > 0.5) | largest jitter (sigma) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for path, m in zip(sys.argv[1:], maps):
        dc = np.abs(m["c"] - ref["c"])
        ds = np.abs(m["s"] - ref["s"])
        off = np.where((dc > 0.05) | (ds > 0.05))[0]
        big = (ref["c"] > 0.5) & (m["c"] > 0.5)
        pdiff = np.where(big & (m["c_period"] != ref["c_period"]))[0]
        jit = np.nanmax(m["jitter"]) if np.any(np.isfinite(m["jitter"])) else float("nan")
        offs = ", ".join("(%.3g, %.3g): c %.3f vs %.3f, s %.3f vs %.3f" % (m["A"][k], m["h"][k], m["c"][k], ref["c"][k], m["s"][k], ref["s"][k]) for k in off)
        pd = ", ".join("(%.3g, %.3g)" % (m["A"][k], m["h"][k]) for k in pdiff)
        print("| t_c/%g | %d | %d | %.3f | %.4f | %.3f | %.4f | %d %s | %d %s | %.2g |" % (m["dt_per_tc"], m["grains"], len(dc), dc.max(), dc.mean(), ds.max(), ds.mean(), len(off),
              "(" + offs + ")" if offs else "", len(pdiff), "(" + pd + ")" if pd else "", jit))


if __name__ == "__main__":
    main()
