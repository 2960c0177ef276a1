#!/usr/bin/env bash
# The checkpoint is portable (format_version 2, docs/checkpoint.md): its engine state and record
# are named, typed, little-endian datasets that any build reads.
#   schema     an independent reader (h5py) checks every field of a cg (cells and neighbour
#              lists) and a DEM (phases, free-flight skipping) checkpoint against the documented
#              schema: the exact set of names, each one's type and length, and values that must
#              agree with the rest of the file (N, t, /state, the id permutation)
#   byteorder  the same checkpoints rewritten with every field big-endian and in another order
#              (what a big-endian machine or another writer would produce) resume to the same
#              /state and /timeseries, bit for bit, as the run that never stopped
#   crossbuild VIBRO2 is a differently configured build (another compiler and -O level, no
#              -march=native): a checkpoint written by either build resumes in the other to the
#              same /state and /timeseries, bit for bit, as a straight run of the first
# usage: portable_test.sh VIBRO CASE [VIBRO2]
set -u
vibro=$1
case_name=$2
vibro2=${3:-}
py=/usr/bin/python3
if ! $py -c 'import h5py, numpy' 2> /dev/null; then
  echo "SKIP: /usr/bin/python3 has no h5py/numpy (Debian python3-h5py python3-numpy)"; exit 0
fi
source "$(dirname "$0")/lib.sh" portable

# three short runs that stop with a checkpoint: cg in cells mode, cg with neighbour lists
# (dense), DEM with phases (sync window in the record) and free-flight skipping (stiff grains:
# enough steps per period for it)
write_scenes() {
  cat > c.cfg <<'CFG'
engine = "cg";
run = { duration = 20.0; sample_dt = 1.0; seed = 4; label = "c"; };
cg = { N = 300; phi = 0.3; gamma = 0.01; tau_s = 3.0; neighbour = "cells"; };
output = { checkpoint = true; };
CFG
  cat > n.cfg <<'CFG'
engine = "cg";
run = { duration = 4.0; sample_dt = 1.0; seed = 5; label = "n"; };
cg = { N = 400; phi = 0.7; alpha = 0.98; tau_s = 2.0; neighbour = "nlist"; };
output = { checkpoint = true; };
CFG
  cat > d.cfg <<'CFG'
engine = "dem";
run = { duration = 0.5; sample_dt = 0.25; seed = 3; label = "d"; };
dem = { N = 40; phi = 0.3; phase = true; skip = true; };
output = { checkpoint = true; };
CFG
}
# the longer run each resumed run must match
longer() { case $1 in c) echo 24 ;; n) echo 5 ;; d) echo 0.75 ;; esac; }
same_as_straight() { # same_as_straight LABEL RESUMED_DIR STRAIGHT_DIR WHAT
  for obj in /state /timeseries; do
    h5diff "$2/$1.h5" "$3/$1.h5" $obj $obj > /dev/null 2>&1 || { echo "FAIL: $4: $1 $obj differs from the straight run"; h5diff -r "$2/$1.h5" "$3/$1.h5" $obj $obj | head -5; fail=1; }
  done
}

case "$case_name" in
  schema)
    write_scenes
    for s in c n d; do "$vibro" run $s.cfg --quiet > /dev/null 2>&1 || { echo "FAIL: run $s"; exit 1; }; done
    $py - c.h5 n.h5 d.h5 <<'EOF' || fail=1
# The schema of docs/checkpoint.md, written here independently of vibro's own tables.
import sys, h5py, numpy as np
F8, I8, U8, I4, U2, U1 = "<f8", "<i8", "<u8", "<i4", "<u2", "|u1"
bad = []
def check(cond, what):
    if not cond:
        bad.append(what)
CG_PARAMS = {"N": I8, "phi": F8, "alpha": F8, "delta": F8, "gamma": F8, "tau_s": F8, "T0": F8, "seed": U8,
             "last_coll": F8, "tc": F8, "neighbour": I4, "melt": F8, "fast_forward": I4}
CG_CELL = dict(n=I8, L=F8, hL=F8, alpha=F8, delta=F8, gamma=F8, tau_s=F8, tc=F8, always_active=I4, t_ref=F8,
               t_now=F8, w_now=F8, w_inf=F8, w_rb=F8, wd_t=F8, wd_stalls=I4, rb_events=U8, ev_since_rb=U8,
               epoch=U8, n_stale=I8, n_aset=I8, mode=I4, nc=I4, lc=F8, inv_lc=F8, ccap=I4, shell=F8, rlist2=F8,
               nl_cap=I4, img=F8, q_cap=I4, q_free=I4, q_ovfh=I4, nslot=U8, mask=U8, cur=I8, next_migrate=I8,
               bw=F8, inv_bw=F8, n_cal=I8, n_ovf=I8, tune_pops=U8, tune_w=F8, cal_work=U8, cal_check=U8,
               cal_pinned=I4, eager_rebase=I4, ncoll=U8, nev=U8, coll_stop=U8, S=F8, t_last_coll=F8, win_t0=F8,
               acc_tdt=F8, w_acc=F8, vir=F8, win_coll0=U8, absorbing=I4, bytes=U8)
CG_DISK = dict(x=F8, y=F8, vx=F8, vy=F8, w=F8, t_last=F8, cslot=I4, ep=U2, ncoll=U8, cx=I4, cy=I4, id=I4)
CG_EVENT = dict(w=F8, cw=F8, type=I4, partner=I4, pcount=U8, cpartner=I4, cpcount=U8, qslot=I4, qnode=I4, apos=I4)
DEM_PARAMS = {k: F8 for k in "phi h A f sigma m E nu e_gg e_gw mu_gg mu_gw g dt_per_tc dt v_tc v0 skin max_overlap T_absorb".split()}
DEM_PARAMS.update(N=I8, seed=I8, threads=I4, phase=I4, sort=I4, contact=I4, skip=I4)
G = "x y z vx vy vz wx wy wz awx awy awz twx twy twz x0 y0 sfx sfy scx scy pvx pvy pvz pwx pwy pwz xb yb zb vzb sb".split()
SERIES = ["T", "floor_frac", "ceil_frac", "coll_rate", "s", "c", "s_shuf", "s_floor"]

def schema_cg(e, N):
    s = {"cg_snapshot": (U8, 1), "emap": (F8, 2048)}
    s.update({"params." + k: (t, 1) for k, t in CG_PARAMS.items()})
    s.update({"cell." + k: (t, 4 if k == "img" else 1) for k, t in CG_CELL.items()})
    s.update({"disk." + k: (t, N) for k, t in CG_DISK.items()})
    s.update({"event." + k: (t, N) for k, t in CG_EVENT.items()})
    c = lambda k: int(e["cell." + k][0])
    s.update({"qnode.t": (F8, c("q_cap")), "qnode.disk": (I4, c("q_cap")), "qnode.next": (I4, c("q_cap"))})
    nc = c("nc")
    s.update({"cells.n": (I4, nc * nc), "cells.disks": (I4, nc * nc * c("ccap")), "cells.rank": (I4, nc * nc),
              "cells.walls": (F8, nc + 1), "cal.head": (I4, c("nslot")), "cal.bits": (U8, c("nslot") // 64),
              "aset": (I4, c("n_aset"))})
    if c("mode") == 2:
        s.update({"nl.list": (U8, N * c("nl_cap")), "nl.n": (I4, N), "nl.cx": (F8, N), "nl.cy": (F8, N)})
    return s

def schema_dem(e, N, phase, ff):
    s = {"dem_snapshot": (U8, 1), "wall": (U1, N), "touch": (U1, N), "id": (I4, N)}
    s.update({"params." + k: (t, 1) for k, t in DEM_PARAMS.items()})
    s.update({"cell." + k: (I8, 1) for k in "step ncoll nimp_floor nimp_ceil rebuilds last_sort".split()})
    s.update({"g." + k: (F8, N) for k in G})
    npair = e["pair.i"].shape[0]
    s.update({"pair." + k: (F8, npair) for k in "sx sy hx hy hz fx fy fz tx ty tz".split()})
    s.update({"pair.i": (I4, npair), "pair.j": (I4, npair), "pair.c": (U1, npair)})
    if ff:
        s.update({"ff.act": (U1, N), "ff.wake": (I8, N), "ff.pwake": (I8, N), "ff.mstep": (I8, N),
                  "ff.grain_steps": (I8, 1), "ff.flights": (I8, 1)})
    return s

def compare(g, want, where):
    names = set(g)
    check(names == set(want), f"{where}: fields {sorted(names - set(want))} not in the schema, "
                              f"{sorted(set(want) - names)} missing")
    for k, (t, n) in want.items():
        if k not in g:
            continue
        d = g[k]
        check(d.ndim == 1, f"{where}/{k}: {d.ndim} dimensions")
        check(d.dtype.str == t, f"{where}/{k}: type {d.dtype.str}, schema {t}")
        check(d.shape[0] == n, f"{where}/{k}: {d.shape[0]} elements, schema {n}")

for path in sys.argv[1:]:
    f = h5py.File(path, "r")
    ck = f["/checkpoint"]
    check(ck.attrs["format_version"] == 2, f"{path}: format_version {ck.attrs['format_version']}")
    e, r = ck["engine"], ck["record"]
    text = f["/scene/text"][()].decode()
    N = len(f["/state/x"])
    if "cg_snapshot" in e:
        compare(e, schema_cg(e, N), path + ":/checkpoint/engine")
        check(e["params.N"][0] == N and e["cell.n"][0] == N, f"{path}: N")
        check(e["cell.t_now"][0] == ck.attrs["t"], f"{path}: cell.t_now {e['cell.t_now'][0]} != t {ck.attrs['t']}")
        check(sorted(e["disk.id"][()]) == list(range(N)), f"{path}: disk.id is not a permutation")
        check(int(e["cell.mode"][0]) == (2 if "nlist" in text else 1), f"{path}: cell.mode {e['cell.mode'][0]}")
        nT = r["T.t"].shape[0]
        rec = {"ks": (I8, 1), "T.t": (F8, nT), "T.y": (F8, nT)}
        rec.update({k: (F8, nT) for k in ["sync", "coll", "cum_t", "cum_vir"]})
        compare(r, rec, path + ":/checkpoint/record")
        # the record's T is the file's /timeseries/T up to the checkpoint
        check(np.array_equal(r["T.y"][()], f["/timeseries/T"][()][:nT]), f"{path}: record T differs from /timeseries/T")
    else:
        ff = int(e["params.skip"][0]) == 1 and "ff.act" in e
        check(ff, f"{path}: the DEM run did not use free-flight skipping (no ff.* fields): the case tests nothing")
        compare(e, schema_dem(e, N, True, ff), path + ":/checkpoint/engine")
        ids = e["id"][()]
        check(sorted(ids) == list(range(N)), f"{path}: id is not a permutation")
        # positions: a grain being stepped (ff.act = 1) is at g.x, g.y, g.z; a free one on its
        # flight from the base (g.xb, g.yb, g.zb at step g.sb, vertical speed g.vzb) under
        # gravity g / (sigma f^2): at the snapshot's step both must be where /state has the
        # grain of that caller's index (up to round-off of the closed form, 1e-9 sigma)
        act = e["ff.act"][()] == 1
        dt = 1.0 / int(f["/results"].attrs["steps_per_period"])
        L = float(f["/results"].attrs["box"])
        gr = e["params.g"][0] / (e["params.sigma"][0] * e["params.f"][0] ** 2)
        k = e["cell.step"][0] - e["g.sb"][()]
        pos = {"x": e["g.xb"][()] + k * e["g.vx"][()] * dt, "y": e["g.yb"][()] + k * e["g.vy"][()] * dt,
               "z": e["g.zb"][()] + k * e["g.vzb"][()] * dt - gr * dt * dt * 0.5 * k * (k + 1)}
        for c in "xyz":
            p = np.where(act, e["g." + c][()], pos[c])
            want = f["/state/" + c][()][ids]
            d = p - want
            if c != "z":
                d -= L * np.round(d / L)
            check(np.abs(d).max() < 1e-9, f"{path}: g.{c} (by id, flights evaluated) differs from /state/{c} by {np.abs(d).max():.3g}")
        check((~act).sum() > 0, f"{path}: no grain in free flight: ff.* untested")
        nser = {k: r[k + ".t"].shape[0] for k in SERIES}
        rec = {"obs.counters": (I8, 5)}
        if "phases" in r:  # the phases of the last frame, once one was taken
            rec["phases"] = (F8, N)
        for k, n in nser.items():
            rec.update({k + ".t": (F8, n), k + ".y": (F8, n)})
        rec.update({"sync.n": (U8, 1), "sync.m": (I8, 1), "sync.count": (I8, 1), "sync.rng": (U8, 1),
                    "sync.period": (I4, N), "sync.phase": (F8, N)})
        m = int(r["sync.m"][0])
        rec.update({"sync.z": (F8, m * N), "sync.vz": (F8, m * N)})
        compare(r, rec, path + ":/checkpoint/record")
        check(e["cell.step"][0] > 0, f"{path}: cell.step {e['cell.step'][0]}")
for b in bad:
    print("FAIL:", b)
print(f"schema: {len(sys.argv) - 1} checkpoints, {len(bad)} problems")
sys.exit(1 if bad else 0)
EOF
    ;;
  byteorder)
    write_scenes
    for s in c n d; do
      "$vibro" run $s.cfg --quiet > /dev/null 2>&1 || { echo "FAIL: run $s"; exit 1; }
      "$vibro" run $s.cfg --set run.duration=$(longer $s) -o straight --quiet > /dev/null 2>&1 || { echo "FAIL: straight $s"; fail=1; }
      $py - $s.h5 be-$s.h5 <<'EOF' || { echo "FAIL: rewrite of $s.h5"; fail=1; }
# every field of /checkpoint/engine and /checkpoint/record big-endian, written in reverse name
# order into groups that track creation order; the checksum attribute is left as it was
import sys, h5py
src, dst = sys.argv[1], sys.argv[2]
with h5py.File(src, "r") as f, h5py.File(dst, "w") as g:
    for k in f:
        if k != "checkpoint":
            f.copy(f[k], g, k)
    ck = g.create_group("checkpoint", track_order=True)
    for a, v in f["/checkpoint"].attrs.items():
        ck.attrs[a] = v
    n = 0
    for part in ["engine", "record"]:
        sg = ck.create_group(part, track_order=True)
        for name in sorted(f["/checkpoint/" + part], reverse=True):
            x = f["/checkpoint/" + part][name][()]
            sg.create_dataset(name, data=x.astype(x.dtype.newbyteorder(">")))
            n += 1
    assert all(d.dtype.byteorder in ">|" for p in ["engine", "record"] for d in ck[p].values())
print(f"{dst}: {n} fields rewritten big-endian", file=sys.stderr)
EOF
      "$vibro" run --resume be-$s.h5 --set run.duration=$(longer $s) -o be --quiet > out.txt 2> err.txt || { echo "FAIL: resume of big-endian $s"; cat err.txt; fail=1; }
      same_as_straight $s be straight "big-endian checkpoint"
    done
    ;;
  crossbuild)
    [ -x "$vibro2" ] || { echo "FAIL: no second build given ($vibro2)"; exit 1; }
    write_scenes
    for s in c n d; do
      "$vibro" run $s.cfg -o a --quiet > /dev/null 2>&1 || { echo "FAIL: run $s (build 1)"; exit 1; }
      "$vibro2" run $s.cfg -o b --quiet > /dev/null 2>&1 || { echo "FAIL: run $s (build 2)"; exit 1; }
      "$vibro" run $s.cfg --set run.duration=$(longer $s) -o straight --quiet > /dev/null 2>&1 || { echo "FAIL: straight $s"; fail=1; }
      # build 2 continues build 1's checkpoint, build 1 continues build 2's
      "$vibro2" run --resume a/$s.h5 --set run.duration=$(longer $s) -o ab --quiet > out.txt 2> err.txt || { echo "FAIL: build 2 resuming build 1's $s"; cat err.txt; fail=1; }
      "$vibro" run --resume b/$s.h5 --set run.duration=$(longer $s) -o ba --quiet > out.txt 2> err.txt || { echo "FAIL: build 1 resuming build 2's $s"; cat err.txt; fail=1; }
      same_as_straight $s ab straight "build 2 from build 1's checkpoint"
      same_as_straight $s ba straight "build 1 from build 2's checkpoint"
    done
    ;;
  *) echo "unknown case $case_name"; exit 2 ;;
esac
exit $fail
