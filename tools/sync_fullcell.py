#!/usr/bin/python3
"""Full-cell synchronization across time steps (tools/sync_fullcell.sh, docs/sync.md).

    /usr/bin/python3 tools/sync_fullcell.py WORK CSV POINTS SEEDS DTPCS N PERIODS  # collect, then summarise
    /usr/bin/python3 tools/sync_fullcell.py CSV                                     # summarise a committed CSV

Collecting reads WORK/<tag>.json (`vibro run --json`) and writes one CSV row per point, step
and seed. The summary prints, per point and step, the seed mean +- standard error of c and s,
then for every pair of steps the difference of the seed means, its combined standard error, and
the largest difference between two steps within one seed."""
import itertools
import json
import math
import os
import subprocess
import sys

COLS = ["h", "A", "phi", "N", "periods", "dt_per_tc", "seed", "t_absorbing", "c", "c_period", "s", "s_floor", "s_shuffled"]


def collect(work, csv, points, seeds, dtpcs, n, periods):
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = "?"
    rows = []
    for pt in points:
        h, A, phi = pt.split(":")
        for d in dtpcs:
            for s in seeds:
                tag = "h%s_A%s_phi%s_N%s_P%s_dt%s_s%s" % (h, A, phi, n, periods, d, s)
                p = os.path.join(work, tag + ".json")
                if not os.path.exists(p):
                    continue
                j = json.load(open(p))
                rows.append([h, A, phi, n, periods, d, s] + [j.get(k) for k in COLS[7:]])
    with open(csv, "w") as out:
        out.write("# tools/sync_fullcell.sh (vibro run scenes/dem_active.cfg, dem.phase = true, default steel, "
                  "1 thread) at commit %s: N = %s, %s periods, points %s, seeds %s, dem.dt_per_tc %s\n" % (
                      commit, n, periods, " ".join(points), " ".join(seeds), " ".join(dtpcs)))
        out.write(",".join(COLS) + "\n")
        for r in rows:
            out.write(",".join("nan" if v is None else ("%.6g" % v if isinstance(v, float) else str(v)) for v in r) + "\n")


def read(csv):
    rows = []
    for line in open(csv):
        if line.startswith("#") or line.startswith("h,"):
            continue
        w = line.strip().split(",")
        rows.append(dict(zip(COLS, w)))
    return rows


def mean_se(v):
    n = len(v)
    m = sum(v) / n
    sd = math.sqrt(sum((x - m) ** 2 for x in v) / (n - 1)) if n > 1 else float("nan")
    return m, sd / math.sqrt(n), n


def summarise(csv):
    rows = read(csv)
    points = []
    for r in rows:
        key = (r["h"], r["A"], r["phi"])
        if key not in points:
            points.append(key)
    for key in points:
        sel = [r for r in rows if (r["h"], r["A"], r["phi"]) == key]
        steps = sorted({int(r["dt_per_tc"]) for r in sel})
        print("\n(h, A, phi) = (%s, %s, %s), N = %s, %s periods" % (key + (sel[0]["N"], sel[0]["periods"])))
        print("| step | seeds | c (mean +- SE) | s (mean +- SE) | c_period (counts) | t_abs (mean +- SE) |")
        print("|---|---|---|---|---|---|")
        by = {}
        for d in steps:
            rs = [r for r in sel if int(r["dt_per_tc"]) == d]
            by[d] = {int(r["seed"]): r for r in rs}
            c = mean_se([float(r["c"]) for r in rs])
            s = mean_se([float(r["s"]) for r in rs])
            ta = [float(r["t_absorbing"]) for r in rs if r["t_absorbing"] != "nan"]
            ta = mean_se(ta) if len(ta) > 1 else (float("nan"), float("nan"), len(ta))
            per = {}
            for r in rs:
                per[r["c_period"]] = per.get(r["c_period"], 0) + 1
            print("| t_c/%d | %d | %.3f +- %.3f | %.3f +- %.3f | %s | %.1f +- %.1f (%d absorbing) |" % (
                d, len(rs), c[0], c[1], s[0], s[1], ", ".join("%s: %d" % kv for kv in sorted(per.items())),
                ta[0], ta[1], ta[2]))
        print("| steps | c: difference of means (combined SE, in SE) | s: difference of means | largest within-seed step difference: c | s |")
        print("|---|---|---|---|---|")
        for a, b in itertools.combinations(steps, 2):
            out = []
            for q in ("c", "s"):
                ma, ea, _ = mean_se([float(r[q]) for r in by[a].values()])
                mb, eb, _ = mean_se([float(r[q]) for r in by[b].values()])
                e = math.hypot(ea, eb)
                out.append("%+.3f (%.3f, %.1f)" % (mb - ma, e, abs(mb - ma) / e if e > 0 else float("nan")))
            for q in ("c", "s"):
                common = set(by[a]) & set(by[b])
                out.append("%.3f" % max(abs(float(by[a][k][q]) - float(by[b][k][q])) for k in common) if common else "-")
            print("| t_c/%d - t_c/%d | %s |" % (b, a, " | ".join(out)))
        allsteps = {q: [] for q in ("c", "s")}
        for q in ("c", "s"):
            for k in set.intersection(*(set(by[d]) for d in steps)):
                v = [float(by[d][k][q]) for d in steps]
                allsteps[q].append(max(v) - min(v))
        if allsteps["c"]:
            print("spread over all steps within one seed: c up to %.3f (median %.3f), s up to %.3f (median %.3f)" % (
                max(allsteps["c"]), sorted(allsteps["c"])[len(allsteps["c"]) // 2],
                max(allsteps["s"]), sorted(allsteps["s"])[len(allsteps["s"]) // 2]))


def main():
    if len(sys.argv) == 2:
        summarise(sys.argv[1])
    elif len(sys.argv) == 8:
        work, csv, points, seeds, dtpcs, n, periods = sys.argv[1:]
        collect(work, csv, points.split(), seeds.split(), dtpcs.split(), n, periods)
        summarise(csv)
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
