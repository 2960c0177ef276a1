#!/usr/bin/python3
"""interop.lammps_roundtrip: `vibro export` -> LAMMPS (Debian lammps, /usr/bin/lmp) -> run.init,
for a DEM and a cg run. LAMMPS reads the exported data file (read_data) and dump (read_dump) and
writes them back (write_data); this script parses what LAMMPS wrote and compares it with what
vibro wrote in its own HDF5 file (h5py: /state, the H5MD frames), converted to LAMMPS units by
the scene's sigma, f (dem: units si) or as is (cg: units lj). Then vibro starts runs from the
LAMMPS file (run.init) and from its own /state: their first frames must equal /state. Bad files
are refused with exit 2, a message naming the field, and no output.
Exits 77 (skipped) when lmp is not installed."""
import math
import os
import shutil
import subprocess
import sys
import tempfile

import h5py
import numpy as np

LMP = shutil.which("lmp") or shutil.which("lmp_serial")
if not LMP:
    print("SKIP: LAMMPS (lmp) is not installed (Debian package lammps)")
    sys.exit(77)
VIBRO = os.environ.get("VIBRO_BIN", "vibro")
SCENES = os.environ["VIBRO_SCENES"]
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from interop_common import check, fails, pclose  # noqa: E402


NOOUT = ["--set", "output.mp4=", "--set", "output.png=", "--set", "output.still=", "--quiet"]


def vibro_run(d, scene, name, *sets):
    cmd = [VIBRO, "run", os.path.join(SCENES, scene), "-o", d, "--set", f"output.hdf5={name}"] + NOOUT
    for s in sets:
        cmd += ["--set", s]
    return subprocess.run(cmd, capture_output=True, text=True)


def parse_data(path):
    """A LAMMPS data file (atom_style sphere): {id: (diameter, density, x, y, z)}, {id: (v, w)}, box."""
    atoms, vel, box, sec = {}, {}, {}, None
    for line in open(path):
        line = line.split("#")[0].strip()
        if not line:
            continue
        w = line.split()
        if w[0] in ("Atoms", "Velocities", "Masses"):
            sec = w[0]
            continue
        if sec is None:
            if len(w) == 4 and w[2].endswith("lo"):
                box[w[2][0]] = (float(w[0]), float(w[1]))
            continue
        if sec == "Atoms":
            atoms[int(w[0])] = [float(x) for x in w[2:7]]
        elif sec == "Velocities":
            vel[int(w[0])] = [float(x) for x in w[1:7]]
    ids = sorted(atoms)
    return np.array([atoms[i] for i in ids]), np.array([vel[i] for i in ids]), box


def lammps(d, units, dim, zb, data, dump, step):
    inp = os.path.join(d, "rt.in")
    with open(inp, "w") as f:
        f.write(f"units {units}\natom_style sphere\ndimension {dim}\nboundary p p {zb}\natom_modify map array\n"
                f"read_data {data}\nwrite_data {d}/b.data nocoeff\n"
                f"read_dump {dump} {step} {'x y z vx vy vz' if dim == 3 else 'x y vx vy'} box yes\n"
                f"write_data {d}/c.data nocoeff\n")
    r = subprocess.run([LMP, "-log", "none", "-screen", os.path.join(d, "lmp.out"), "-in", inp], capture_output=True, text=True)
    check(r.returncode == 0, f"lmp exited {r.returncode}: {open(os.path.join(d, 'lmp.out')).read()[-2000:]}")
    return os.path.join(d, "b.data"), os.path.join(d, "c.data")


def roundtrip(engine, scene, sets, frame):
    with tempfile.TemporaryDirectory() as d:
        r = vibro_run(d, scene, "run.h5", *sets)
        check(r.returncode == 0, f"{engine}: vibro run exited {r.returncode}: {r.stderr}")
        f = h5py.File(os.path.join(d, "run.h5"), "r")
        sc = f["scene"].attrs
        dem = engine == "dem"
        N, phi = int(sc[f"{engine}.N"]), float(sc[f"{engine}.phi"])
        L = math.sqrt(math.pi * N / (4 * phi))
        s, fr_ = (float(sc["dem.sigma"]), float(sc["dem.f"])) if dem else (1.0, 1.0)
        st = f["state"]
        zf = float(st.attrs["z_floor"]) if dem else 0.0
        for fmt, out in (("lammps-data", "a.data"), ("lammps-dump", "a.dump")):
            r = subprocess.run([VIBRO, "export", os.path.join(d, "run.h5"), "--format", fmt, "-o", os.path.join(d, out), "-q"])
            check(r.returncode == 0, f"{engine}: vibro export --format {fmt} exited {r.returncode}")
        step = int(f["particles/all/position/step"][frame])
        b, c = lammps(d, "si" if dem else "lj", 3 if dem else 2, "f" if dem else "p", os.path.join(d, "a.data"),
                      os.path.join(d, "a.dump"), step)
        # what LAMMPS wrote back, against vibro's /state (h5py), in LAMMPS units
        atoms, vel, box = parse_data(b)
        check(atoms.shape == (N, 5), f"{engine}: LAMMPS wrote {atoms.shape[0]} atoms, expected {N}")
        check(abs(box["x"][1] - box["x"][0] - L * s) <= 1e-14 * L * s, f"{engine}: LAMMPS box {box['x']}, expected L = {L * s}")
        check(np.allclose(atoms[:, 0], s, rtol=1e-15), f"{engine}: diameters")
        want_pos = [st["x"][:] * s, st["y"][:] * s, (st["z"][:] - zf) * s if dem else np.zeros(N)]
        for k, name in enumerate("xyz"):
            same = pclose(atoms[:, 2 + k], want_pos[k], L * s, 1e-15 * L * s) if k < 2 else \
                np.allclose(atoms[:, 2 + k], want_pos[k], rtol=0, atol=1e-15 * L * s)
            check(same, f"{engine}: LAMMPS {name} != /state/{name}")
        vnames = ["vx", "vy", "vz"] + (["wx", "wy", "wz"] if dem else [])
        for k, name in enumerate(vnames):
            want = st[name][:] * (s * fr_ if name[0] == "v" else fr_) if (dem or name in ("vx", "vy")) else np.zeros(N)
            check(np.allclose(vel[:, k], want, rtol=1e-15, atol=1e-300), f"{engine}: LAMMPS {name} != /state/{name}")
        # read_dump of frame `frame` against the H5MD frame
        atoms_c, vel_c, _ = parse_data(c)
        P = f["particles/all/position/value"][frame]
        V = f["particles/all/velocity/value"][frame]
        z0 = f["observables/z_floor/value"][frame] if dem else 0.0
        for k in range(3 if dem else 2):
            sh = z0 if k == 2 else 0.0
            check(np.allclose(atoms_c[:, 2 + k], (P[:, k] - sh) * s, rtol=0, atol=1e-15 * L * s),
                  f"{engine}: read_dump component {k} != H5MD frame {frame}")
            check(np.allclose(vel_c[:, k], V[:, k] * s * fr_, rtol=1e-15), f"{engine}: read_dump velocity {k} != frame {frame}")
        # run.init from LAMMPS' file and from vibro's own /state: frame 0 is the configuration
        for name, init in (("from_lmp.h5", b), ("from_state.h5", os.path.join(d, "run.h5"))):
            r = vibro_run(d, scene, name, *sets, f"run.init={init}", "run.duration=" + ("0.5" if dem else "5"),
                          "output.frame_dt=" + ("0.5" if dem else "5"))
            check(r.returncode == 0, f"{engine}: run.init = {init} exited {r.returncode}: {r.stderr}")
            if r.returncode:
                continue
            g = h5py.File(os.path.join(d, name), "r")
            P0 = g["particles/all/position/value"][0]
            V0 = g["particles/all/velocity/value"][0]
            zf0 = g["observables/z_floor/value"][0] if dem else 0.0
            check(pclose(P0[:, 0], st["x"][:], L, 1e-13 * L) and pclose(P0[:, 1], st["y"][:], L, 1e-13 * L),
                  f"{engine}: run.init = {os.path.basename(init)}: frame 0 x, y != /state")
            if dem:
                check(np.allclose(P0[:, 2] - zf0, st["z"][:] - zf, rtol=0, atol=1e-13), f"{engine}: run.init: frame 0 z != /state")
            for k, nm in enumerate(["vx", "vy", "vz"][: 3 if dem else 2]):
                check(np.allclose(V0[:, k], st[nm][:], rtol=1e-12, atol=1e-14), f"{engine}: run.init: frame 0 {nm} != /state")
            T0 = g["timeseries/T"][0]
            Tst = 0.5 * np.mean(st["vx"][:] ** 2 + st["vy"][:] ** 2)
            check(abs(T0 - Tst) <= 1e-12 * Tst, f"{engine}: run.init: T(0) = {T0}, /state gives {Tst}")
        # bad files: exit 2, the field named, no output
        lines = open(b).read().split("\n")
        i = lines.index("Atoms # sphere") + 2
        bad = {}
        w = lines[i].split()
        w[2] = repr(float(w[2]) * 1.1)
        bad["has diameter"] = lines[:i] + [" ".join(w)] + lines[i + 1:]
        w1, w2 = lines[i].split(), lines[i + 1].split()
        w2[4:7] = w1[4:7]
        bad["overlap by"] = lines[:i + 1] + [" ".join(w2)] + lines[i + 2:]
        bad["holds"] = [x.replace(f"{N} atoms", f"{N - 1} atoms") for x in lines]
        for n_bad, (what, content) in enumerate(bad.items()):
            p = os.path.join(d, f"b{n_bad}.data")
            open(p, "w").write("\n".join(content))
            r = vibro_run(d, scene, "bad.h5", *sets, f"run.init={p}")
            check(r.returncode == 2 and what in r.stderr and "run.init" in r.stderr,
                  f"{engine}: bad file ({what}): exit {r.returncode}, stderr {r.stderr!r}")
            check(not os.path.exists(os.path.join(d, "bad.h5")), f"{engine}: bad file ({what}) left an output")
            print(f"ok: {engine}: bad file refused: {r.stderr.strip()}")
        print(f"ok: {engine}: {N} grains through LAMMPS read_data/read_dump/write_data and back through run.init")


roundtrip("dem", "dem_active.cfg", ["dem.N=200", "run.duration=2", "output.trajectory=true", "output.frame_dt=0.5"], 2)
roundtrip("cg", "cg_active.cfg", ["cg.N=300", "run.duration=40", "output.trajectory=true", "output.frame_dt=10"], 2)
if fails:
    print(f"{len(fails)} failure(s)")
    sys.exit(1)
print("all checks passed")
