#!/usr/bin/python3
"""Draw the paper's Fig. 2a/2b at E = 200 GPa from the `vibro transition` scans of
tools/fig2ab_transition.sh: T_ss(phi) of the DEM cell on the paths h = 1.88 (a) and h = 1.63 (b),
one curve per amplitude A, hot starts (filled, solid) and cold starts (open, dashed) as the mean
over seeds of each value (absorbed runs count as T = 0), phi_c (hot) marked below each curve with
its error. Prints one line per scan: the verdict and its evidence (/results of each file).

Input: a directory with the scans as h<digits>_A<digits>[_N<n>][_lammps][_tol<digits>].csv (tools/transition_csv.py
exports, kept in docs/data/fig2ab_transition: the figure is drawn from these alone) or .h5 (vibro
transition outputs; a stem's .csv is preferred to its .h5; the reader is tools/transition_plot.py's).
_N<n>: N grains (else 1000); _lammps: the LAMMPS-equivalent contact mode (dem.contact = lammps);
_tol<digits>: the scan refined to that tol (else 0.0125); a point is drawn at its finest tol.
--contact and --N choose which scans are drawn (default: vibro's contact law, N = 1000);
--reference draws the default scans (vibro's law, N = 1000) at the same (h, A) beside them (faint,
x and + markers) and prints the comparison.

  /usr/bin/python3 tools/fig2ab_transition.py docs/data/fig2ab_transition -o media/fig2ab_transition.png
  /usr/bin/python3 tools/fig2ab_transition.py docs/data/fig2ab_transition --contact lammps --reference \\
      -o media/fig2ab_transition_lammps.png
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

NAME = re.compile(r"h(\d)(\d+)_A(\d)(\d+)(?:_N(\d+))?(_lammps)?(?:_tol(\d)(\d+))?$")
PANELS = (1.88, 1.63)


def load(work):
    files = {}
    for ext in (".h5", ".csv"):  # a stem's CSV replaces its HDF5 file
        for path in glob.glob(os.path.join(work, "h*_A*" + ext)):
            files[os.path.basename(path)[:-len(ext)]] = path
    scans = []
    for stem in sorted(files):
        m = NAME.match(stem)
        if not m:
            continue
        path = files[stem]
        h0, h1, a0, a1, n, lmp, t0, t1 = m.groups()
        try:
            key, runs, vals, res = read(path)
        except (OSError, KeyError, IndexError) as e:  # a scan still running or interrupted has no table yet
            print("fig2ab_transition.py: %s skipped (%s)" % (path, e), file=sys.stderr)
            continue
        scans.append(dict(h=float(h0 + "." + h1), A=float(a0 + "." + a1), N=int(n or 1000),
                          contact="lammps" if lmp else "vibro", tol=float(t0 + "." + t1) if t0 else 0.0125,
                          key=key, runs=runs, vals=vals, res=res, path=path))
    return scans


def finest(scans):
    # one scan per (h, A, N, contact): the finest tol (a finer tol continues the coarser scan)
    best = {}
    for s in scans:
        k = (s["h"], s["A"], s["N"], s["contact"])
        if k not in best or s["tol"] < best[k]["tol"]:
            best[k] = s
    return [best[k] for k in sorted(best)]


def report(s):
    r, runs = s["res"], s["runs"]
    unconv = int((runs["converged"] == 0).sum())
    print("h = %.2f  A = %.3f  N = %d  contact %s  tol %g: %s, phi_c = %.4f +- %.4f (cold %.4f), Fisher p = %.3g, x0 = %.4f, "
          "T below / above = %.3g / %.3g, %d runs (%d not converged), %.0f s wall in its last invocation, status %s\n    evidence: %s"
          % (s["h"], s["A"], s["N"], s["contact"], s["tol"], r.get("order", "?"), float(r.get("phi_c", math.nan)), float(r.get("phi_c_err", math.nan)),
             float(r.get("phi_c_cold", math.nan)), float(r.get("fisher_p", math.nan)), float(r.get("x0", math.nan)),
             float(r.get("T_below", math.nan)), float(r.get("T_above", math.nan)), len(runs[s["key"]]), unconv,
             float(r.get("wall_s", math.nan)), r.get("status", "?"), r.get("evidence", "")))


def compare(s, ref):
    """Print scan s against its reference (vibro's law, N = 1000) at the same (h, A): phi_c, the
    verdicts, and the seed-mean T_ss of each start at every phi both scans ran, with the difference
    in combined errors (the errors are the seed means' standard errors; absorbed runs count as 0)."""
    r, q = s["res"], ref["res"]
    pc, pe, qc, qe = (float(x.get(k, math.nan)) for x in (r, q) for k in ("phi_c", "phi_c_err"))
    print("  against vibro's law, N = 1000 (tol %g): phi_c %.4f +- %.4f against %.4f +- %.4f, difference %+.4f +- %.4f "
          "(bracket half-widths added in quadrature); %s against %s"
          % (ref["tol"], pc, pe, qc, qe, pc - qc, math.hypot(pe, qe), r.get("order", "?"), q.get("order", "?")))
    v, w, key = s["vals"], ref["vals"], s["key"]
    for start, name in ((0, "hot"), (1, "cold")):
        for i in np.argsort(v[key]):
            if v["start"][i] != start:
                continue
            j = np.nonzero((w["start"] == start) & np.isclose(w[key], v[key][i]))[0]
            if not len(j):
                continue
            j = j[0]
            a, ae, b, be = v["T_mean"][i], v["T_err"][i], w["T_mean"][j], w["T_err"][j]
            ce = math.hypot(ae, be)
            print("    %s phi = %.5g: T_ss %.4g +- %.2g (%d/%d active) against %.4g +- %.2g (%d/%d): %+.4g, %s"
                  % (name, v[key][i], a, ae, v["n_active"][i], v["n"][i], b, be, w["n_active"][j], w["n"][j], a - b,
                     "%.1f combined errors" % (abs(a - b) / ce) if ce > 0 else "both 0"))


def curve(ax, s, c, lw, label, grey):
    v, key = s["vals"], s["key"]
    for start, ls in ((0, "-"), (1, "--")):
        m = v["start"] == start
        o = np.argsort(v[key][m])
        ax.errorbar(v[key][m][o], v["T_mean"][m][o], yerr=v["T_err"][m][o], color=c, ls=ls, marker="x+"[start] if grey else "os"[start],
                    mfc=c if start == 0 else "none", ms=4 if grey else 5, capsize=2, lw=lw, alpha=0.35 if grey else 1,
                    label=label if start == 0 else None)


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("work")
    ap.add_argument("-o", "--out", default="media/fig2ab_transition.png")
    ap.add_argument("--contact", default="vibro", choices=("vibro", "lammps"), help="the scans drawn: this contact law")
    ap.add_argument("--N", type=int, default=1000, help="the scans drawn: this N")
    ap.add_argument("--reference", action="store_true",
                    help="also draw the scans of vibro's law at N = 1000 at the same (h, A), faint, and print the comparison")
    a = ap.parse_args(argv)
    loaded = load(a.work)
    every = finest(loaded)
    scans = [s for s in every if s["contact"] == a.contact and s["N"] == a.N]
    if not scans:
        sys.exit("fig2ab_transition.py: no h*_A* transition scans (contact %s, N = %d) in %s" % (a.contact, a.N, a.work))
    for s in sorted(loaded, key=lambda s: (s["contact"], s["N"], s["h"], s["A"], -s["tol"])):
        report(s)
    refs = {}
    if a.reference and (a.contact, a.N) != ("vibro", 1000):
        refs = {(s["h"], s["A"]): s for s in every if s["contact"] == "vibro" and s["N"] == 1000}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    amps = sorted({s["A"] for s in scans})
    cmap = plt.get_cmap("viridis")
    colour = {A: cmap(i / max(len(amps) - 1, 1) * 0.85) for i, A in enumerate(amps)}
    n_ref = 0
    for s in sorted(scans, key=lambda s: (s["h"], s["A"])):
        if s["h"] not in PANELS:
            continue
        ax = axes[PANELS.index(s["h"])]
        c = colour[s["A"]]
        ref = refs.get((s["h"], s["A"]))
        if ref is not None:
            n_ref += 1
            print("h = %.2f  A = %.3f  N = %d  contact %s  tol %g:" % (s["h"], s["A"], s["N"], s["contact"], s["tol"]))
            compare(s, ref)
            curve(ax, ref, c, 0.8, "A = %.3f, vibro's law, N = 1000: %s" % (s["A"], ref["res"].get("order", "?")), True)
        curve(ax, s, c, 1, "A = %.3f: %s" % (s["A"], s["res"].get("order", "?")), False)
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
    law = "vibro's contact law" if a.contact == "vibro" else "LAMMPS-equivalent contacts (dem.contact = lammps)"
    fig.suptitle("DEM, steel E = 200 GPa, N = %d, %s, vibro transition per path point\nhot starts filled/solid, cold "
                 "(v0 = 0.02 sigma f) open/dashed; bars below 0: phi_c (hot) +- error%s"
                 % (a.N, law, "; faint, x/+: vibro's law at N = 1000 at the same point" if n_ref else ""), fontsize=8)
    fig.tight_layout()
    fig.savefig(a.out, dpi=130)
    print("wrote %s (%d scans%s)" % (a.out, len(scans), ", %d reference scans" % n_ref if n_ref else ""))


if __name__ == "__main__":
    main(sys.argv[1:])
