#!/usr/bin/python3
"""Plot the result of `vibro transition`: T_ss against the scanned key, hot and cold starts,
and the verdict.

Reads FILE.h5 written by `vibro transition` (/tables/transition: one row per run;
/tables/transition_values: per value and start; /results: order, phi_c, ...), or the same scan
as FILE.csv written from it by tools/transition_csv.py (what docs/data keeps). Left: every run's
T_ss (hot: filled red circles, cold: blue squares; runs absorbed plotted at T = 0; runs not
converged after their extensions as open markers) and the seed mean with its error; the band is
phi_c +- its error from hot starts, the dotted line phi_c from cold starts. Right: the fraction
of seeds that stayed active, hot and cold. The title states the verdict and its evidence.

  /usr/bin/python3 tools/transition_plot.py FILE.h5|FILE.csv -o FILE.png [--log]
"""
import argparse
import math
import textwrap

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def attr(a, k, default=float("nan")):
    if k not in a:
        return default
    v = a[k]
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.ndarray) and v.shape == ():
        v = v[()]
    return v.decode() if isinstance(v, bytes) else v


def read(path):
    """(key, runs, vals, res) of a scan: FILE.h5 of vibro transition, or its CSV export"""
    if path.endswith(".csv"):
        from transition_csv import read_scan
        return read_scan(path)
    with h5py.File(path, "r") as f:
        r = f["/tables/transition"]
        key = attr(r.attrs, "key", "x")
        runs = {k: np.asarray(r[k]) for k in r.keys()}
        v = f["/tables/transition_values"]
        vals = {k: np.asarray(v[k]) for k in v.keys()}
        res = {k: attr(f["/results"].attrs, k) for k in f["/results"].attrs.keys()}
    return key, runs, vals, res


def draw(ax, axf, key, runs, vals, res, log):
    x = runs[key]
    for start, col, mk, name in ((0, "tab:red", "o", "hot"), (1, "tab:blue", "s", "cold")):
        m = runs["start"] == start
        dead = runs["absorbed"][m] == 1
        T = np.where(dead, 0.0, runs["T_ss"][m])
        conv = runs["converged"][m] == 1
        xs = x[m] + (0.0 if start == 0 else 0.0)
        ax.scatter(xs[conv], T[conv], s=14, color=col, marker=mk, alpha=0.5, label="%s runs (converged)" % name)
        if (~conv).any():
            ax.scatter(xs[~conv], T[~conv], s=22, facecolors="none", edgecolors=col, marker=mk,
                       label="%s runs not converged" % name)
        mv = vals["start"] == start
        o = np.argsort(vals[key][mv])
        vx, vT, ve = vals[key][mv][o], vals["T_mean"][mv][o], vals["T_err"][mv][o]
        ax.errorbar(vx, vT, yerr=ve, color=col, lw=1, capsize=2, label="%s: mean over seeds" % name)
        frac = vals["n_active"][mv][o] / np.maximum(vals["n"][mv][o], 1)
        axf.plot(vx, frac, marker=mk, color=col, label=name)
    pc, pe = float(res.get("phi_c", np.nan)), float(res.get("phi_c_err", np.nan))
    if math.isfinite(pc):
        for a in (ax, axf):
            a.axvspan(pc - pe, pc + pe, color="0.8", zorder=0, label="phi_c (hot) = %.4g +- %.2g" % (pc, pe) if a is ax else None)
    pcc = float(res.get("phi_c_cold", np.nan))
    if math.isfinite(pcc):
        for a in (ax, axf):
            a.axvline(pcc, color="tab:blue", ls=":", label="phi_c (cold) = %.4g" % pcc if a is ax else None)
    if log:
        ax.set_yscale("symlog", linthresh=1e-6)
        ax.set_ylim(bottom=0)
    ax.set_xlabel(key)
    ax.set_ylabel("T_ss")
    ax.legend(fontsize=7)
    axf.set_xlabel(key)
    axf.set_ylabel("fraction of seeds active")
    axf.set_ylim(-0.05, 1.05)
    axf.legend(fontsize=7)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("h5", help="FILE.h5 of vibro transition or its CSV (tools/transition_csv.py)")
    ap.add_argument("-o", "--out", required=True)
    ap.add_argument("--log", action="store_true", help="symmetric-log T axis")
    a = ap.parse_args()
    key, runs, vals, res = read(a.h5)
    fig, (ax, axf) = plt.subplots(1, 2, figsize=(11, 4.6), gridspec_kw={"width_ratios": [2, 1]})
    draw(ax, axf, key, runs, vals, res, a.log)
    n_unconv = int((runs["converged"] == 0).sum())
    title = "%s: %s (%d runs, %d not converged)" % (res.get("status", "?"), res.get("order", "?"), len(runs[key]), n_unconv)
    fig.suptitle(title + "\n" + "\n".join(textwrap.wrap(str(res.get("evidence", "")), 150)), fontsize=8)
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)


if __name__ == "__main__":
    main()
