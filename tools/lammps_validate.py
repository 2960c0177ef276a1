"""Table of tools/lammps_validate.sh: for each point (h, A, phi) and code (vibro default,
vibro LAMMPS mode, LAMMPS), T over drive periods 51-100 and 101-200 (mean +- standard error
over the seeds, m (sigma f)^2), how many seeds became absorbing (T < 1e-6 to the end) and
when (first period from which T stays below 1e-6), and the absorbing decay: the factor by
which T falls per drive period, a least-squares fit of ln T over the samples with
1e-8 < T < 1e-3 after T last exceeded 1e-3 (only where T falls below 1e-3 for good). Then,
per point, the LAMMPS mode's distance from LAMMPS in combined standard errors of the seeds
(with one LAMMPS seed: against the mode's seed spread, marked *).
With CSV=path in the environment, the per-run figures are also written there (one row per
point, code and seed; the run tag's SUFFIX, e.g. _N1000_P200_dt30, names the run length and step).
SUFFIX may list several, comma-separated: a seed is taken from the first that has it (e.g.
_N1000_P200_dt30,_N1000_P80_dt30: 80-period runs where no 200-period one exists; a run gives T
over a window only if it covers the window, so such runs give t_abs and the decay only).
With DECADES=1, a last table gives the collapse decade by decade at the absorbing points, from
the runs in WORK (their series; MERGE rows have none): the last time T is at or above 1e-1 ..
1e-8 and, per decade, the decay per period it implies, 0.1^(1 / time spent in the decade).
With MERGE=path (such a CSV, e.g. docs/data/lammps_validate_steel.csv), a run whose output is not
in WORK is taken from that file's row (lmp and vibro are deterministic: the same scene and seed
give the same figures), a run in both is checked against its row (a warning on stderr if they
differ), and CSV then holds every row of MERGE, updated, plus the new ones.

    /usr/bin/python3 tools/lammps_validate.py WORK POINTS SEEDS SIGMA F [SUFFIX]"""
import math
import os
import sys

import h5py
import numpy as np

work, points, seeds = sys.argv[1], sys.argv[2].split(), sys.argv[3].split()
suffixes = (sys.argv[6] if len(sys.argv) > 6 else "").split(",")
sigma, f = float(sys.argv[4]), float(sys.argv[5])
T_ABS = 1e-6


def vibro_series(path):
    with h5py.File(path, "r") as h:
        return np.array(h["timeseries/t"]), np.array(h["timeseries/T"])


def lammps_series(path):
    t, T, spp, on = [], [], None, False
    for line in open(path):
        w = line.split()
        if w[:2] == ["Step", "v_Th"]:
            on = True
            continue
        if on:
            if len(w) == 2 and w[0].isdigit():
                t.append(int(w[0]))
                T.append(float(w[1]))
            else:
                on = False
    return np.array(t, float), np.array(T) / (sigma * f) ** 2




def stats(t, T):
    out = {}
    for a, b in ((50, 100), (100, 200)):
        m = (t > a) & (t <= b)
        out["T%d" % b] = T[m].mean() if m.any() and t[-1] >= b else float("nan")  # whole window only
    above = np.where(T >= T_ABS)[0]
    absorbed = T[-1] < T_ABS
    out["t_abs"] = t[above[-1] + 1] if absorbed and len(above) else (t[0] if absorbed else float("nan"))
    hi = np.where(T >= 1e-3)[0]
    start = hi[-1] + 1 if len(hi) else 0
    m = (np.arange(len(T)) >= start) & (T > 1e-8) & (T < 1e-3)
    out["decay"] = math.exp(np.polyfit(t[m], np.log(T[m]), 1)[0]) if absorbed and m.sum() >= 8 else float("nan")
    # the collapse decade by decade: the last time T is at or above 10^-k (k = 1..8)
    for k in range(1, 9):
        w = np.where(T >= 10.0 ** -k)[0]
        out["last%d" % k] = t[w[-1]] if absorbed and len(w) else float("nan")
    return out


def ms(v):
    v = np.array([x for x in v if not math.isnan(x)])
    if len(v) == 0:
        return "-"
    if len(v) == 1:
        return "%.4g" % v[0]
    return "%.4g +- %.2g" % (v.mean(), v.std(ddof=1) / math.sqrt(len(v)))


def mean_se(v):
    v = np.array([x for x in v if not math.isnan(x)])
    if len(v) < 2:
        return (v[0] if len(v) else float("nan")), float("nan"), len(v)
    return v.mean(), v.std(ddof=1) / math.sqrt(len(v)), len(v)


print("| h | A | phi | code | seeds | T (51-100) | T (101-200) | absorbing | t_abs (periods) | decay per period |")
print("|---|---|---|---|---|---|---|---|---|---|")
table = {}
csv_rows = []
KEYS = ("T100", "T200", "t_abs", "decay")
merged = {}  # (h, A, phi, code, seed, run) -> figures, in the file's order
if os.environ.get("MERGE"):
    for line in open(os.environ["MERGE"]):
        w = line.strip().split(",")
        if line.startswith("#") or w[0] == "h" or len(w) != 10:
            continue
        merged[tuple(w[:6])] = dict(zip(KEYS, (float(x) for x in w[6:])))
n_merged = 0


def get_run(h, A, phi, code, s, suf):
    """The figures of one run: from WORK (checked against MERGE's row if it has one), else
    MERGE's row, else None."""
    global n_merged
    tag = "h%s_A%s_phi%s_s%s%s" % (h, A, phi, s, suf)
    key = (h, A, phi, code, s, suf.lstrip("_"))
    if code == "lmp":
        p = os.path.join(work, "lmp_%s.log" % tag)
        found = os.path.exists(p) and os.path.exists(p[:-4] + ".spp")  # else not run, or still running
        if found:
            steps, T = lammps_series(p)
            found = len(steps) >= 2
        if found:
            # steps per period and the step at which the run starts (in.vibro_T)
            spp, start = (int(x) for x in open(p[:-4] + ".spp").read().split())
            t = (steps - start) / spp
            keep = (t >= 0) & ((steps - start) % (spp // 4) == 0)
            t, T = t[keep], T[keep]
    else:
        p = os.path.join(work, "%s_%s.h5" % (code, tag))
        found = os.path.exists(p)
        if found:
            t, T = vibro_series(p)
    if not found:
        if key in merged:  # run earlier, recorded
            n_merged += 1
            return merged[key]
        return None
    r = stats(t, T)
    if key in merged:
        old = merged[key]
        if any(not (math.isnan(old[k]) and math.isnan(r[k])) and float("%.6g" % r[k]) != old[k] for k in KEYS):
            print("lammps_validate.py: %s differs from MERGE's row: %s against %s" % (",".join(key), r, old),
                  file=sys.stderr)
    merged[key] = r
    csv_rows.append(key)
    return r


for pt in points:
    h, A, phi = pt.split(":")
    for code in ("vibro", "lammps", "lmp"):
        rows = []
        for s in seeds:
            for suf in suffixes:  # the first run length (suffix) that has this seed
                r = get_run(h, A, phi, code, s, suf)
                if r is not None:
                    rows.append(r)
                    break
        if not rows:
            continue
        table[(pt, code)] = rows
        name = {"vibro": "vibro default", "lammps": "vibro LAMMPS mode", "lmp": "LAMMPS"}[code]
        nab = sum(1 for r in rows if not math.isnan(r["t_abs"]))
        print("| %s | %s | %s | %s | %d | %s | %s | %d/%d | %s | %s |" % (
            h, A, phi, name, len(rows), ms([r["T100"] for r in rows]), ms([r["T200"] for r in rows]), nab, len(rows),
            ms([r["t_abs"] for r in rows]), ms([r["decay"] for r in rows])))

if n_merged:
    print("\n(%d runs taken from %s)" % (n_merged, os.environ["MERGE"]))
if os.environ.get("CSV"):
    with open(os.environ["CSV"], "w") as out:
        try:
            import subprocess
            commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
        except OSError:
            commit = "?"
        out.write("# tools/lammps_validate.sh (tools/lammps_validate.py at %s%s): one row per run; default steel "
                  "(E = 200 GPa, nu 0.3, e 0.9, mu 0.3) unless the run column names E; run = N, periods, dt_per_tc "
                  "(N1000_P200_dt30: N = 1000, 200 periods, t_c/30); code vibro = default contact, lammps = "
                  "dem.contact lammps, lmp = Debian's LAMMPS 29Sep2021\n" % (
                      commit, ", rows merged with " + os.environ["MERGE"] if os.environ.get("MERGE") else ""))
        out.write("h,A,phi,code,seed,run,T_51_100,T_101_200,t_abs,decay_per_period\n")
        for key, r in merged.items() if os.environ.get("MERGE") else ((k, merged[k]) for k in csv_rows):
            out.write("%s,%s,%s,%s,%s,%s,%.6g,%.6g,%.6g,%.6g\n" % (key + tuple(r[k] for k in KEYS)))

# The target: the LAMMPS mode within 2 combined standard errors of LAMMPS, figure by figure:
# |mean_mode - mean_lmp| / sqrt(se_mode^2 + se_lmp^2) (n/a below 2 seeds with a value in either;
# in brackets the pooled-spread figure, not used for the verdict;
# a T window where every run of both is below the absorbing threshold is not compared: its
# values, 1e-10 to 1e-50, are what remains of the decay, which t_abs and decay measure).
# With a single LAMMPS seed (and >= 3 of the mode), marked *: |mean_mode - x_lmp| /
# sqrt(se_mode^2 + sd_mode^2), the mode's seed standard deviation standing for the scatter of one
# LAMMPS run (the two are the same law, so their seeds scatter alike if the mode is right).
print()
print("| h | A | phi | absorbing (mode / LAMMPS) | LAMMPS mode - LAMMPS, in combined standard errors (in brackets: against the pooled seed spread): T (51-100) | T (101-200) | t_abs | decay | all within 2 |")
print("|---|---|---|---|---|---|---|---|---|")
for pt in points:
    if (pt, "lammps") not in table or (pt, "lmp") not in table:
        continue
    cells, ok, nz = [], True, 0
    for key in ("T100", "T200", "t_abs", "decay"):
        m1, e1, n1 = mean_se([r[key] for r in table[(pt, "lammps")]])
        m2, e2, n2 = mean_se([r[key] for r in table[(pt, "lmp")]])
        if n1 == 0 and n2 == 0:
            cells.append("- (neither)")
        elif key[0] == "T" and all(r[key] < T_ABS for c in ("lammps", "lmp") for r in table[(pt, c)] if not math.isnan(r[key])):
            cells.append("- (absorbed)")  # decay remnants: t_abs and decay measure them
        elif n2 == 1 and n1 >= 3:
            # one LAMMPS seed: its scatter estimated by the mode's seed-to-seed spread
            v = np.array([r[key] for r in table[(pt, "lammps")] if not math.isnan(r[key])])
            z = abs(m1 - m2) / math.hypot(e1, v.std(ddof=1))
            ok &= z <= 2
            nz += 1
            cells.append("%.2f*" % z)
        elif n1 < 2 or n2 < 2 or math.isnan(e1) or math.isnan(e2) or e1 + e2 == 0:
            cells.append("n/a (%d / %d seeds)" % (n1, n2))
        else:
            z = abs(m1 - m2) / math.hypot(e1, e2)
            ok &= z <= 2
            nz += 1
            # the same difference against the seed spread pooled over both codes (one law, so one
            # spread if the mode is right): a standard deviation from 3 seeds is itself uncertain
            # by about half, the pooled one from n1 + n2 - 2 degrees of freedom
            sp = math.sqrt(((n1 - 1) * (e1 * math.sqrt(n1)) ** 2 + (n2 - 1) * (e2 * math.sqrt(n2)) ** 2) / (n1 + n2 - 2))
            cells.append("%.2f (%.2f)" % (z, abs(m1 - m2) / (sp * math.sqrt(1.0 / n1 + 1.0 / n2))))
    nab = ["%d/%d" % (sum(1 for r in table[(pt, c)] if not math.isnan(r["t_abs"])), len(table[(pt, c)]))
           for c in ("lammps", "lmp")]
    print("| %s | %s | %s | %s / %s | %s | %s |" % (tuple(pt.split(":")) + tuple(nab) + (
        " | ".join(cells), ("yes" if ok else "**no**") if nz else "n/a")))

if os.environ.get("DECADES"):
    print()
    print("The collapse decade by decade (runs with a series; mean +- standard error over the seeds): last period with T >= 10^-k, and the decay per period 0.1^(1 / periods in the decade)")
    print()
    print("| h | A | phi | code | seeds | " + " | ".join("1e-%d" % k for k in range(1, 9)) + " | " +
          " | ".join("decay 1e-%d..1e-%d" % (k, k + 1) for k in range(2, 8)) + " |")
    print("|---" * (5 + 8 + 6) + "|")
    for pt in points:
        for code in ("lammps", "lmp"):
            rows = [r for r in table.get((pt, code), []) if "last1" in r and not math.isnan(r["t_abs"])]
            if len(rows) < 2:
                continue
            cells = [ms([r["last%d" % k] for r in rows]) for k in range(1, 9)]
            cells += [ms([0.1 ** (1.0 / (r["last%d" % (k + 1)] - r["last%d" % k])) if r["last%d" % (k + 1)] > r["last%d" % k]
                          else float("nan") for r in rows]) for k in range(2, 8)]
            print("| %s | %s | %s | %s | %d | %s |" % (tuple(pt.split(":")) + (
                {"lammps": "vibro LAMMPS mode", "lmp": "LAMMPS"}[code], len(rows), " | ".join(cells))))
