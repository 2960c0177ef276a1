#!/usr/bin/python3
"""Write a `vibro transition` scan as one small CSV that survives the build directory: every run
of FILE.h5's /tables/transition (with its t_absorbing from FILE.h5.runs/, where the run files
are still there), every value of /tables/transition_values, and the verdict (/results) in the
header. tools/transition_plot.py and tools/fig2ab_transition.py read it back (read_scan).

Columns: kind (run or value), KEY (the scanned key, e.g. dem.phi), start (hot or cold), seed,
round, status (0 ok), T_ss, T_ss_err, T_ss_drift (sigma), T_final, absorbing, absorbed,
converged, t_end, extensions, wall_s, t_absorbing (drive periods or tau-hat; empty when the
run never fell below the threshold or its file is gone), n_active, n, T_mean, T_err (value rows:
the seed mean of T, absorbed runs counted as 0, and its error).
Header lines start with '#': '# made by: ...' (what the caller passes with --made-by, e.g. the
command, commit, N, dt, seeds), '# result NAME = VALUE' for each /results attribute.

  /usr/bin/python3 tools/transition_csv.py FILE.h5 -o FILE.csv [--made-by TEXT]...
"""
import argparse
import csv
import io
import math
import os
import sys

import h5py
import numpy as np

RUN_COLS = ("seed", "round", "status", "T_ss", "T_ss_err", "T_ss_drift", "T_final", "absorbing", "absorbed",
            "converged", "t_end", "extensions", "wall_s")
VALUE_COLS = ("n_active", "n", "T_mean", "T_err")
INT_COLS = {"seed", "round", "status", "absorbing", "absorbed", "converged", "extensions", "n_active", "n"}
START = {0: "hot", 1: "cold"}


def text(v):
    if isinstance(v, bytes):
        v = v.decode()
    if isinstance(v, np.ndarray) and v.shape == ():
        v = v[()]
    if isinstance(v, bytes):
        v = v.decode()
    if isinstance(v, (float, np.floating)):
        return "%.10g" % v
    if isinstance(v, (int, np.integer)):
        return "%d" % v
    return str(v).replace("\n", " ")


def number(col, v):
    if col in INT_COLS:
        return "%d" % int(v)
    v = float(v)
    return "" if math.isnan(v) else "%.7g" % v


def run_dir(h5, start, x, seed):
    # the run's directory as vibro transition names it (cmd_transition.c: "%s_%.10g_s%ld")
    return os.path.join(h5 + ".runs", "%s_%.10g_s%d" % (START[start], x, seed))


def t_absorbing(h5, start, x, seed):
    path = os.path.join(run_dir(h5, start, x, seed), "run.h5")
    try:
        with h5py.File(path, "r") as f:
            t = float(f["/results"].attrs.get("t_absorbing", math.nan))
    except (OSError, KeyError):
        return ""
    return "" if not math.isfinite(t) or t < 0 else "%.7g" % t


def run_facts(h5, runs, key):
    # what the runs' own files say of the step and the cell (the first run file still there)
    for i in range(len(runs[key])):
        path = os.path.join(run_dir(h5, int(runs["start"][i]), float(runs[key][i]), int(runs["seed"][i])), "run.h5")
        try:
            with h5py.File(path, "r") as f:
                a = f["/results"].attrs
                facts = ["%s = %s" % (k, text(a[k])) for k in ("engine", "dt", "steps_per_period") if k in a]
                scene = text(f["/scene/text"][()]) if "/scene/text" in f else ""
        except (OSError, KeyError):
            continue
        return ", ".join(facts) + (" (dt in s)" if facts else "") + \
            ("; scene of the first run: " + " ".join(scene.split()) if scene else "")
    return "no run files left beside the table"


def export(h5, made_by):
    with h5py.File(h5, "r") as f:
        r = f["/tables/transition"]
        key = text(r.attrs["key"])
        runs = {k: np.asarray(r[k]) for k in r.keys()}
        v = f["/tables/transition_values"]
        vals = {k: np.asarray(v[k]) for k in v.keys()}
        res = {k: text(f["/results"].attrs[k]) for k in sorted(f["/results"].attrs.keys())}
    out = io.StringIO()
    for m in made_by:
        out.write("# made by: %s\n" % m.replace("\n", " "))
    out.write("# runs: %s\n" % run_facts(h5, runs, key))
    out.write("# runs: %d, %d not converged, %.0f s of run wall time in all (the runs' wall_s summed)\n"
              % (len(runs[key]), int((runs["converged"] == 0).sum()), float(np.sum(runs["wall_s"]))))
    for k, val in res.items():
        out.write("# result %s = %s\n" % (k, val))
    cols = ("kind", key, "start") + RUN_COLS + ("t_absorbing",) + VALUE_COLS
    w = csv.writer(out, lineterminator="\n")
    w.writerow(cols)
    order = np.lexsort((runs["seed"], runs["start"], runs[key]))
    for i in order:
        st, x, seed = int(runs["start"][i]), float(runs[key][i]), int(runs["seed"][i])
        row = ["run", "%.10g" % x, START[st]] + [number(c, runs[c][i]) if c in runs else "" for c in RUN_COLS]
        row += [t_absorbing(h5, st, x, seed)] + [""] * len(VALUE_COLS)
        w.writerow(row)
    for i in np.lexsort((vals["start"], vals[key])):
        row = ["value", "%.10g" % float(vals[key][i]), START[int(vals["start"][i])]] + [""] * (len(RUN_COLS) + 1)
        row += [number(c, vals[c][i]) for c in VALUE_COLS]
        w.writerow(row)
    return out.getvalue()


def read_scan(path):
    """The scan in a CSV written by export(), in the shape of transition_plot.read():
    (key, runs, vals, res) with numpy columns (start 0 hot / 1 cold)."""
    res, lines = {}, []
    with open(path) as f:
        for line in f:
            if line.startswith("# result "):
                k, _, val = line[len("# result "):].rstrip("\n").partition(" = ")
                try:
                    res[k] = float(val) if k not in ("order", "evidence", "status", "key") else val
                except ValueError:
                    res[k] = val
            elif not line.startswith("#"):
                lines.append(line)
    rows = list(csv.DictReader(lines))
    key = [c for c in rows[0].keys() if c not in ("kind", "start") + RUN_COLS + ("t_absorbing",) + VALUE_COLS][0]

    def table(kind, cols):
        sel = [r for r in rows if r["kind"] == kind]
        t = {key: np.array([float(r[key]) for r in sel]),
             "start": np.array([0 if r["start"] == "hot" else 1 for r in sel])}
        for c in cols:
            if c in INT_COLS:
                t[c] = np.array([int(r[c]) for r in sel])
            else:
                t[c] = np.array([float(r[c]) if r[c] != "" else math.nan for r in sel])
        return t

    return key, table("run", RUN_COLS + ("t_absorbing",)), table("value", VALUE_COLS), res


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("h5")
    ap.add_argument("-o", "--out", required=True)
    ap.add_argument("--made-by", action="append", default=[], help="a provenance line for the header (repeatable)")
    a = ap.parse_args(argv)
    try:
        s = export(a.h5, a.made_by)
    except (OSError, KeyError) as e:
        sys.exit("transition_csv.py: %s: %s" % (a.h5, e))
    tmp = a.out + ".tmp"
    with open(tmp, "w") as f:
        f.write(s)
    os.replace(tmp, a.out)


if __name__ == "__main__":
    main(sys.argv[1:])
