#!/usr/bin/python3
"""tools/lammps_restart.sh's two steps.

    /usr/bin/python3 tools/lammps_restart.py perturb IN.data OUT.data
        every position, velocity and spin of a LAMMPS data file (atom_style sphere, as
        dem_lammps_state writes it) moved by one ulp, up or down at random (seed 1)
    /usr/bin/python3 tools/lammps_restart.py compare STATE.data VIBRO LMP.dump LMP_ULP.dump SIGMA
        at every frame, the largest difference over the grains of vibro against lmp and of lmp
        (one ulp moved) against lmp: positions in sigma (periodic in x, y), velocities relative to
        the largest velocity component, spins relative to the largest spin; the ratio of the two
        velocity columns, and at the end the largest velocity jump of vibro - lmp from one frame to
        the next against lmp's own at that frame (a term computed otherwise shows as a jump that
        lmp against itself does not have)."""
import sys

import numpy as np


def perturb(src, dst):
    rng = np.random.default_rng(1)
    out, sec = [], None
    for line in open(src):
        w = line.split()
        if line.startswith("Atoms"):
            sec = 4  # id type diameter density | x y z
        elif line.startswith("Velocities"):
            sec = 1  # id | vx vy vz wx wy wz
        if sec and len(w) >= 4 and w[0].isdigit():
            w = w[:sec] + ["%.17g" % np.nextafter(float(x), np.inf if rng.random() < 0.5 else -np.inf) if float(x) != 0 else x
                           for x in w[sec:]]
            line = " ".join(w) + "\n"
        out.append(line)
    open(dst, "w").write("".join(out))


def read_dump(path):
    frames = []
    for block in open(path).read().split("ITEM: TIMESTEP\n")[1:]:
        lines = block.strip().split("\n")
        a = np.array([[float(x) for x in l.split()] for l in lines[8:]])
        frames.append(a[np.argsort(a[:, 0])][:, 1:])
    return frames


def read_vibro(path):
    frames, cur, steps = [], [], []
    for line in open(path):
        if line.startswith("F"):
            if cur:
                frames.append(np.array(cur))
            cur = []
            steps.append(int(line.split()[1]))
        else:
            cur.append([float(x) for x in line.split()[1:]])
    frames.append(np.array(cur))
    return steps, frames


def compare(state, vibro, dump, dump_ulp, sigma):
    box = float(open(state).read().split("xlo")[0].split()[-1])
    steps, v = read_vibro(vibro)
    a, b = read_dump(dump), read_dump(dump_ulp)

    def dist(x, y):
        d = x[:, :3] - y[:, :3]
        d[:, :2] -= box * np.round(d[:, :2] / box)
        return (np.abs(d).max() / sigma, np.abs(x[:, 3:6] - y[:, 3:6]).max() / np.abs(y[:, 3:6]).max(),
                np.abs(x[:, 6:9] - y[:, 6:9]).max() / max(np.abs(y[:, 6:9]).max(), 1e-300))

    n = min(len(v), len(a), len(b))
    print("| step | vibro - lmp: x (sigma) | v (rel.) | w (rel.) | lmp, one ulp moved, - lmp: x | v | w | ratio of the v columns |")
    print("|---|---|---|---|---|---|---|---|")
    rows = []
    for k in range(n):
        dv, du = dist(v[k], a[k]), dist(b[k], a[k])
        rows.append((dv, du))
        print("| %d | %.1e | %.1e | %.1e | %.1e | %.1e | %.1e | %s |" % ((steps[k],) + dv + du + (
            "%.0f" % (dv[1] / du[1]) if du[1] > 0 else "-",)))
    jumps = [(rows[k][0][1] / max(rows[k - 1][0][1], 1e-300), steps[k], rows[k][1][1] / max(rows[k - 1][1][1], 1e-300))
             for k in range(2, n)]
    ratio = [rows[k][0][1] / rows[k][1][1] for k in range(1, n) if rows[k][1][1] > 0 and rows[k][0][1] < 1e-4]
    print("\nlargest growth of vibro - lmp (v) from one frame to the next: x%.3g by step %d (lmp against itself: x%.3g)" % max(jumps))
    if ratio:
        print("vibro - lmp against lmp - lmp (v) while below 1e-4: %.3g to %.3g (median %.3g)" % (
            min(ratio), max(ratio), sorted(ratio)[len(ratio) // 2]))


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "perturb":
        perturb(sys.argv[2], sys.argv[3])
    elif len(sys.argv) == 7 and sys.argv[1] == "compare":
        compare(sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5], float(sys.argv[6]))
    else:
        sys.exit(__doc__)
