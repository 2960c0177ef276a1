#!/usr/bin/python3
"""Draw the paper's Fig. 2a/2b at E = 200 GPa from the `vibro transition` scans of
tools/fig2ab_transition.sh: T_ss(phi) of the DEM cell on the paths h = 1.88 (a) and h = 1.63 (b),
one curve per amplitude A, hot starts (filled, solid) and cold starts (open, dashed) as the mean
over seeds of each value (absorbed runs count as T = 0), phi_c (hot) marked below each curve with
its error. Prints one line per scan: the verdict and its evidence (/results of each file).

Input: a directory with h<digits>_A<digits>[_N<n>].h5 (vibro transition outputs; the reader is
tools/transition_plot.py's).

  /usr/bin/python3 tools/fig2ab_transition.py build/fig2ab_t -o media/fig2ab_transition.png
"""
import argparse
import glob
import math
import os
import re
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from transition_plot import read  # noqa: E402

NAME = re.compile(r"h(\d)(\d+)_A(\d)(\d+)(?:_N(\d+))?$")
PANELS = (1.88, 1.63)


def load(work):
    scans = []
    for path in sorted(glob.glob(os.path.join(work, "h*_A*.h5"))):
        m = NAME.match(os.path.basename(path)[:-3])
        if not m:
            continue
        h0, h1, a0, a1, n = m.groups()
        try:
            key, runs, vals, res = read(path)
        except (OSError, KeyError) as e:  # a scan still running or interrupted has no table yet
            print("fig2ab_transition.py: %s skipped (%s)" % (path, e), file=sys.stderr)
            continue
        scans.append(dict(h=float(h0 + "." + h1), A=float(a0 + "." + a1), N=int(n or 1000), key=key,
                          runs=runs, vals=vals, res=res, path=path))
    return scans


def report(s):
    r, runs = s["res"], s["runs"]
    unconv = int((runs["converged"] == 0).sum())
    print("h = %.2f  A = %.3f  N = %d: %s, phi_c = %.4f +- %.4f (cold %.4f), Fisher p = %.3g, x0 = %.4f, "
          "T below / above = %.3g / %.3g, %d runs (%d not converged), %.0f s wall in its last invocation, status %s\n    evidence: %s"
          % (s["h"], s["A"], s["N"], r.get("order", "?"), float(r.get("phi_c", math.nan)), float(r.get("phi_c_err", math.nan)),
             float(r.get("phi_c_cold", math.nan)), float(r.get("fisher_p", math.nan)), float(r.get("x0", math.nan)),
             float(r.get("T_below", math.nan)), float(r.get("T_above", math.nan)), len(runs[s["key"]]), unconv,
             float(r.get("wall_s", math.nan)), r.get("status", "?"), r.get("evidence", "")))


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("work")
    ap.add_argument("-o", "--out", default="media/fig2ab_transition.png")
    a = ap.parse_args(argv)
    scans = load(a.work)
    if not scans:
        sys.exit("fig2ab_transition.py: no h*_A*.h5 transition scans in %s" % a.work)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    amps = sorted({s["A"] for s in scans})
    cmap = plt.get_cmap("viridis")
    colour = {A: cmap(i / max(len(amps) - 1, 1) * 0.85) for i, A in enumerate(amps)}
    for s in sorted(scans, key=lambda s: (s["h"], s["A"], s["N"])):
        report(s)
        if s["h"] not in PANELS:
            continue
        ax = axes[PANELS.index(s["h"])]
        v, key, c = s["vals"], s["key"], colour[s["A"]]
        order = str(s["res"].get("order", "?"))
        for start, ls, face in ((0, "-", c), (1, "--", "none")):
            m = v["start"] == start
            o = np.argsort(v[key][m])
            lab = ("A = %.3f%s: %s" % (s["A"], "" if s["N"] == 1000 else " N = %d" % s["N"], order)) if start == 0 else None
            ax.errorbar(v[key][m][o], v["T_mean"][m][o], yerr=v["T_err"][m][o], color=c, ls=ls, marker="os"[start],
                        mfc=face, ms=5, capsize=2, lw=1, label=lab)
        pc, pe = float(s["res"].get("phi_c", math.nan)), float(s["res"].get("phi_c_err", math.nan))
        if math.isfinite(pc):
            ax.errorbar([pc], [-0.01 - 0.008 * amps.index(s["A"])], xerr=[pe], color=c, marker="|", ms=10, capsize=3)
    for ax, h, tag in zip(axes, PANELS, "ab"):
        ax.set_title("(%s) h = %.2f sigma" % (tag, h), fontsize=10)
        ax.set_xlabel("phi")
        ax.axhline(0, color="0.7", lw=0.5)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="upper left")
    axes[0].set_ylabel("T_ss (sigma f)^2, mean over seeds (absorbed = 0)")
    fig.suptitle("DEM, steel E = 200 GPa, N = 1000 (N = 2000 where labelled), vibro transition per path point: hot starts filled/solid, "
                 "cold (v0 = 0.02 sigma f) open/dashed; bars below 0: phi_c (hot) +- error", fontsize=9)
    fig.tight_layout()
    fig.savefig(a.out, dpi=130)
    print("wrote %s" % a.out)


if __name__ == "__main__":
    main(sys.argv[1:])
