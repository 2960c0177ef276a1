#!/usr/bin/env bash
# Files vibro reads but did not necessarily write, damaged or edited: the trajectory of
# `vibro render` and the checkpoint of `vibro run --resume`. Each bad file is refused with exit 2,
# a message naming the object, and no output written. The files are made by vibro and then
# changed with h5py (Debian's python3-h5py, run by /usr/bin/python3).
# usage: untrusted_test.sh VIBRO CASE
set -u
vibro=$1
case_name=$2
py=/usr/bin/python3
if ! $py -c 'import h5py, numpy' 2> /dev/null; then
  echo "SKIP: /usr/bin/python3 has no h5py/numpy (Debian python3-h5py python3-numpy)"; exit 0
fi
source "$(dirname "$0")/lib.sh" untrusted
expect_refused() { # expect_refused TEXT CMD...: exit 2, TEXT in stderr, no output file
  local text=$1; shift
  rm -rf outdir
  "$@" -o outdir > out.txt 2> err.txt
  local got=$?
  if [ "$got" -ne 2 ]; then echo "FAIL: '$*' exited $got, expected 2"; cat err.txt; fail=1; fi
  if ! grep -qF -- "$text" err.txt; then echo "FAIL: '$*': stderr lacks: $text"; echo "--- stderr:"; cat err.txt; fail=1; fi
  if [ -e outdir ]; then echo "FAIL: '$*' wrote outputs: $(ls -A outdir)"; fail=1; fi
}
edit() { # edit SRC DST PYTHON: copy SRC to DST and run PYTHON on it with f = h5py.File(DST, "r+")
  cp "$1" "$2"
  $py - "$2" <<EOF || { echo "FAIL: the edit of $2 failed"; fail=1; }
import sys, h5py, numpy as np, zlib, struct
f = h5py.File(sys.argv[1], "r+")
CODES = {"<f8": 0, "<i8": 1, "<u8": 2, "<i4": 3, "<u2": 4, "|u1": 5}
def fields(g):
    # a snapshot group in canonical form: every dataset in name order as
    # u8 name length, name, u8 type code, u64 count, little-endian elements
    out = b""
    for name in sorted(g):
        d = g[name]
        le = d.dtype.newbyteorder("<") if d.dtype.byteorder == ">" else d.dtype
        x = d[()].astype(le)
        out += bytes([len(name)]) + name.encode() + bytes([CODES[le.str]]) + struct.pack("<Q", x.size) + x.tobytes()
    return out
def crc(f):
    # the checkpoint checksum as README "Resuming a run" documents it
    tag = b"vibro checkpoint crc32 v2"
    ck = f["/checkpoint"]
    parts = [tag, fields(f["/checkpoint/engine"]), fields(f["/checkpoint/record"]),
             f["/scene/text"][()], struct.pack("<d", ck.attrs["t"]), ck.attrs["at"].encode()]
    c = 0
    for p in parts:
        p = p if isinstance(p, bytes) else p.encode()
        c = zlib.crc32(struct.pack("<Q", len(p)) + p, c)
    return c
def rewrite(path, data):
    del f[path]
    f.create_dataset(path, data=data)
$3
f.close()
EOF
}

case "$case_name" in
  render)
    cat > t.cfg <<'CFG'
engine = "cg";
run = { duration = 4.0; sample_dt = 1.0; seed = 2; label = "t"; };
cg = { N = 50; phi = 0.3; tau_s = 2.0; };
output = { trajectory = true; frame_dt = 1.0; };
CFG
    "$vibro" run t.cfg --quiet > /dev/null 2>&1 || { echo "FAIL: the trajectory run failed"; exit 1; }
    # the file as written renders
    "$vibro" render t.h5 --quiet -o good --set output.png=f > out.txt 2> err.txt || { echo "FAIL: render of a good file"; cat err.txt; fail=1; }
    [ -f good/f_000004.png ] || { echo "FAIL: good/f_000004.png missing"; ls good; fail=1; }
    P=/particles/all
    # velocity [F][N][50]: read past the frame buffer before (a heap overflow, SIGSEGV)
    edit t.h5 b1.h5 "rewrite('$P/velocity/value', np.zeros((5, 50, 50)))"
    expect_refused "$P/velocity/value: has [5][50][50], expected [5][50][2] (as $P/position/value)" "$vibro" render b1.h5 --set output.png=f
    edit t.h5 b2.h5 "rewrite('$P/velocity/value', np.zeros((5, 49, 2)))"
    expect_refused "$P/velocity/value: has [5][49][2], expected [5][50][2]" "$vibro" render b2.h5 --set output.png=f
    edit t.h5 b3.h5 "rewrite('$P/position/value', np.zeros((5, 50, 7)))"
    expect_refused "$P/position/value: has [5][50][7], expected [frames >= 1][grains in 1..100000000][2 (cg) or 3 (dem)]" "$vibro" render b3.h5 --set output.png=f
    edit t.h5 b4.h5 "rewrite('$P/position/value', np.zeros((5, 100)))"
    expect_refused "$P/position/value: has [5][100], expected 3 dimensions" "$vibro" render b4.h5 --set output.png=f
    edit t.h5 b5.h5 "rewrite('$P/position/value', np.zeros((5, 50, 2), dtype=np.int32))"
    expect_refused "$P/position/value: holds integer data, expected floating-point" "$vibro" render b5.h5 --set output.png=f
    edit t.h5 b6.h5 "rewrite('$P/position/time', np.arange(4.0))"
    expect_refused "$P/position/time: has [4], expected [5] (one time per frame" "$vibro" render b6.h5 --set output.png=f
    edit t.h5 b7.h5 "f['$P/box/edges/value'][0, 0, 0] = float('nan')"
    expect_refused "$P/box/edges/value: edge 0 = nan sigma, expected in (0, 1e9]" "$vibro" render b7.h5 --set output.png=f
    edit t.h5 b8.h5 "d = f['$P/position/value']; x = d[...]; x[3, 17, 1] = float('inf'); d[...] = x"
    expect_refused "$P/position/value: frame 3, grain 17, component 1 is inf, expected a finite number" "$vibro" render b8.h5 --set output.png=f
    edit t.h5 b9.h5 "rewrite('$P/time_since_collision/value', np.zeros((5, 51)))"
    expect_refused "$P/time_since_collision/value: has [5][51], expected [5][50]" "$vibro" render b9.h5 --set output.png=f
    # a link out of the file: not followed
    edit t.h5 b10.h5 "v = f['$P/velocity/value'][()]; del f['$P/velocity/value']; f['$P/velocity/value'] = h5py.ExternalLink('t.h5', '$P/velocity/value')"
    expect_refused "$P/velocity/value is missing" "$vibro" render b10.h5 --set output.png=f
    # parts that do not belong together: a scene of 60 disks over a trajectory of 50
    edit t.h5 b11.h5 "t = f['/scene/text'][()].decode().replace('N = 50', 'N = 60'); rewrite('/scene/text', t)"
    expect_refused "holds 50 grains in 2 dimensions; the scene in /scene/text is engine = \"cg\" with N = 60" "$vibro" render b11.h5 --set output.png=f
    edit t.h5 b12.h5 "rewrite('/scene/text', np.arange(3.0))"
    expect_refused "/scene/text: holds floating-point data, expected string" "$vibro" render b12.h5 --set output.png=f
    edit t.h5 b13.h5 "rewrite('/scene/text', np.bytes_(b'engine = \"cg\";\\x00 cg = { N = 3; };'))"
    expect_refused "/scene/text: the string holds a NUL byte at offset 14" "$vibro" render b13.h5 --set output.png=f
    ;;
  resume)
    cat > c.cfg <<'CFG'
engine = "cg";
run = { duration = 30.0; sample_dt = 1.0; seed = 4; label = "c"; };
cg = { N = 300; phi = 0.3; gamma = 0.01; tau_s = 3.0; };
output = { checkpoint = true; };
CFG
    "$vibro" run c.cfg --quiet > /dev/null 2>&1 || { echo "FAIL: the cg run failed"; exit 1; }
    cat > d.cfg <<'CFG'
engine = "dem";
run = { duration = 1.0; sample_dt = 0.25; seed = 3; label = "d"; };
dem = { N = 60; phi = 0.3; E = 1e8; phase = true; };
output = { checkpoint = true; };
CFG
    "$vibro" run d.cfg --quiet > /dev/null 2>&1 || { echo "FAIL: the dem run failed"; exit 1; }
    # the file as written resumes, exactly (the checks changed nothing of what is restored)
    "$vibro" run --resume c.h5 --set run.duration=31 -o good --quiet > out.txt 2> err.txt || { echo "FAIL: resume of a good file"; cat err.txt; fail=1; }
    "$vibro" run c.cfg --set run.duration=31 -o straight --quiet > /dev/null 2>&1 || { echo "FAIL: straight cg run"; fail=1; }
    "$vibro" run --resume d.h5 --set run.duration=2 -o good --quiet > out.txt 2> err.txt || { echo "FAIL: resume of a good DEM file"; cat err.txt; fail=1; }
    "$vibro" run d.cfg --set run.duration=2 -o straight --quiet > /dev/null 2>&1 || { echo "FAIL: straight dem run"; fail=1; }
    for obj in /timeseries/T /timeseries/collisions /state/x /state/vy; do
      h5diff good/c.h5 straight/c.h5 $obj $obj > /dev/null || { echo "FAIL: cg $obj differs between the resumed and the straight run"; fail=1; }
    done
    for obj in /timeseries/T /state/z /state/wx; do
      h5diff good/d.h5 straight/d.h5 $obj $obj > /dev/null || { echo "FAIL: dem $obj differs between the resumed and the straight run"; fail=1; }
    done
    # the checksum of the file as written is the one this test computes (README's definition)
    edit c.h5 same.h5 "assert f['/checkpoint'].attrs['crc32'] == crc(f), (f['/checkpoint'].attrs['crc32'], crc(f))"
    # single bit flips anywhere in what --resume trusts: every one refused (before: 300 of 300
    # flips in /checkpoint/record resumed with exit 0 and wrong time series)
    $py - c.h5 > flips.txt <<'EOF'
import sys, h5py, random
f = h5py.File(sys.argv[1], "r")
random.seed(7)
for g in ["/checkpoint/record"] * 12 + ["/checkpoint/engine"] * 12 + ["/scene/text"] * 6:
    if g == "/scene/text":
        t = f[g][()]
        while True:  # a flip that makes a NUL byte is refused before the checksum: not this case
            k, b = random.randrange(len(t)), random.randrange(8)
            if t[k] ^ (1 << b):
                break
        print(g, k, b)
        continue
    names = sorted(n for n in f[g] if f[g][n].size > 0)
    part = g + "/" + random.choice(names)
    print(part, random.randrange(f[part].size * f[part].dtype.itemsize), random.randrange(8))
EOF
    i=0
    while read -r part byte bit; do
      i=$((i + 1))
      if [ "$part" = /scene/text ]; then
        edit c.h5 flip.h5 "t = bytearray(f['$part'][()]); t[$byte] ^= 1 << $bit; rewrite('$part', bytes(t).decode('latin-1'))"
      else
        edit c.h5 flip.h5 "d = f['$part']; x = d[...]; b = x.view(np.uint8); b[$byte] ^= 1 << $bit; d[...] = b.view(x.dtype)"
      fi
      expect_refused "/checkpoint fails its checksum" "$vibro" run --resume flip.h5 --set run.duration=31
    done < flips.txt
    [ $i -eq 30 ] || { echo "FAIL: $i bit flips tried, expected 30"; fail=1; }
    edit c.h5 t.h5 "f['/checkpoint'].attrs['t'] = f['/checkpoint'].attrs['t'] * (1 + 1e-15)"
    expect_refused "/checkpoint fails its checksum" "$vibro" run --resume t.h5 --set run.duration=31
    # N edited in /scene/text, checksum made to match: the snapshot's own N is checked
    edit c.h5 n.h5 "t = f['/scene/text'][()].decode().replace('N = 300', 'N = 400'); rewrite('/scene/text', t); f['/checkpoint'].attrs['crc32'] = crc(f)"
    expect_refused "/checkpoint/engine holds N = 300 disks, /scene/text has cg.N = 400" "$vibro" run --resume n.h5 --set run.duration=31
    edit c.h5 phi.h5 "t = f['/scene/text'][()].decode().replace('phi = 0.3', 'phi = 0.31'); rewrite('/scene/text', t); f['/checkpoint'].attrs['crc32'] = crc(f)"
    expect_refused "/checkpoint/engine holds a box of side" "$vibro" run --resume phi.h5 --set run.duration=31
    edit c.h5 g.h5 "t = f['/scene/text'][()].decode().replace('gamma = 0.01', 'gamma = 0.02'); rewrite('/scene/text', t); f['/checkpoint'].attrs['crc32'] = crc(f)"
    expect_refused "/checkpoint/engine was made with cg.gamma = 0.01" "$vibro" run --resume g.h5 --set run.duration=31
    edit d.h5 dn.h5 "t = f['/scene/text'][()].decode().replace('N = 60', 'N = 61'); rewrite('/scene/text', t); f['/checkpoint'].attrs['crc32'] = crc(f)"
    expect_refused "/checkpoint/engine holds N = 60 grains, /scene/text has dem.N = 61" "$vibro" run --resume dn.h5 --set run.duration=2
    # another engine's snapshot under the scene
    edit c.h5 e.h5 "g = h5py.File('d.h5', 'r'); del f['/checkpoint/engine']; g.copy(g['/checkpoint/engine'], f['/checkpoint'], 'engine'); f['/checkpoint'].attrs['crc32'] = crc(f)"
    expect_refused "/checkpoint/engine: cg restore: not a cg snapshot (no field cg_snapshot of type u64), but the scene in /scene/text has engine = \"cg\"" "$vibro" run --resume e.h5 --set run.duration=31
    # a field missing, or of another width, with the checksum made to match
    edit c.h5 f1.h5 "del f['/checkpoint/engine/event.qnode']; f['/checkpoint'].attrs['crc32'] = crc(f)"
    expect_refused "/checkpoint/engine: cg restore: field event.qnode is missing or of another type or size" "$vibro" run --resume f1.h5 --set run.duration=31
    edit c.h5 f2.h5 "rewrite('/checkpoint/engine/cell.t_now', np.array([1.0], dtype=np.float32))"
    expect_refused "/checkpoint/engine/cell.t_now: holds floating-point data of 4 bytes, expected f64" "$vibro" run --resume f2.h5 --set run.duration=31
    edit c.h5 f3.h5 "del f['/checkpoint/engine/params.tau_s']; f['/checkpoint'].attrs['crc32'] = crc(f)"
    expect_refused "/checkpoint/engine: cg restore: field params.tau_s is missing" "$vibro" run --resume f3.h5 --set run.duration=31
    # indices repeated (every disk id 0), checksum made to match: found by the restore
    # itself, after the output directory exists; the continuation is not written
    edit c.h5 f5.h5 "d = f['/checkpoint/engine/disk.id']; d[...] = 0; f['/checkpoint'].attrs['crc32'] = crc(f)"
    rm -rf out5
    "$vibro" run --resume f5.h5 --set run.duration=31 -o out5 > out.txt 2> err.txt
    got=$?
    [ $got -eq 2 ] || { echo "FAIL: resume of f5.h5 exited $got, expected 2"; cat err.txt; fail=1; }
    grep -qF "indices out of range or repeated" err.txt || { echo "FAIL: f5.h5: stderr lacks the reason"; cat err.txt; fail=1; }
    [ -z "$(ls -A out5 2> /dev/null)" ] || { echo "FAIL: f5.h5 wrote outputs: $(ls -A out5)"; fail=1; }
    edit d.h5 f4.h5 "del f['/checkpoint/record/sync.z']; f['/checkpoint'].attrs['crc32'] = crc(f)"
    expect_refused "/checkpoint/record: DEM observables: field sync.* of the checkpoint's record is missing" "$vibro" run --resume f4.h5 --set run.duration=2
    # a compressed chunk that does not decode (before: reported as "no /checkpoint in it")
    cp d.h5 z.h5
    $py - z.h5 <<'EOF' || { echo "FAIL: chunk edit"; fail=1; }
import sys, h5py
f = h5py.File(sys.argv[1], "r")
d = f["/checkpoint/record/sync.z"]
assert d.compression == "gzip", d.compression
info = d.id.get_chunk_info(0)
f.close()
with open(sys.argv[1], "r+b") as g:
    g.seek(info.byte_offset + info.size // 2)
    g.write(b"\xff" * 16)
EOF
    expect_refused "/checkpoint/record/sync.z: cannot read its" "$vibro" run --resume z.h5 --set run.duration=2
    expect_err_z=$(grep -c "does not decode" err.txt); [ "$expect_err_z" = 1 ] || { echo "FAIL: no 'does not decode'"; fail=1; }
    # malformed parts
    edit c.h5 m1.h5 "del f['/checkpoint'].attrs['crc32']"
    expect_refused "/checkpoint has no checksum (attribute crc32): written by a vibro before checkpoints carried one" "$vibro" run --resume m1.h5 --set run.duration=31
    edit c.h5 m2.h5 "f['/checkpoint'].attrs['t'] = 'soon'"
    expect_refused "/checkpoint attribute t: holds string data, expected floating-point" "$vibro" run --resume m2.h5 --set run.duration=31
    edit c.h5 m3.h5 "del f['/checkpoint/record']; f['/checkpoint/record'] = np.zeros(10)"
    expect_refused "/checkpoint/record: not a group" "$vibro" run --resume m3.h5 --set run.duration=31
    edit c.h5 m4.h5 "rewrite('/checkpoint/engine/disk.x', np.zeros((300, 2)))"
    expect_refused "/checkpoint/engine/disk.x: has [300][2], expected 1 dimension" "$vibro" run --resume m4.h5 --set run.duration=31
    edit c.h5 m7.h5 "f['/checkpoint/engine/bad-name'] = np.zeros(3)"
    expect_refused "/checkpoint/engine: member \"bad-name\" is not a field name" "$vibro" run --resume m7.h5 --set run.duration=31
    edit c.h5 m5.h5 "f['/checkpoint'].attrs['t'] = np.array([1.0, 2.0])"
    expect_refused "/checkpoint attribute t: has [2], expected one value" "$vibro" run --resume m5.h5 --set run.duration=31
    edit c.h5 m6.h5 "del f['/checkpoint/record']"
    expect_refused "/checkpoint/record is missing" "$vibro" run --resume m6.h5 --set run.duration=31
    # a checkpoint of a later layout version is refused, naming both versions
    edit c.h5 v2.h5 "f['/checkpoint'].attrs['format_version'] = np.int64(3)"
    expect_refused "/checkpoint format_version = 3 (written by vibro" "$vibro" run --resume v2.h5 --set run.duration=31
    # and so is one of the first layout (the raw memory of one build; no format_version)
    edit c.h5 v1.h5 "del f['/checkpoint'].attrs['format_version']"
    expect_refused "/checkpoint format_version = 1 (written by vibro" "$vibro" run --resume v1.h5 --set run.duration=31
    edit c.h5 v3.h5 "f['/checkpoint'].attrs['format_version'] = 'one'"
    expect_refused "/checkpoint attribute format_version: holds string data" "$vibro" run --resume v3.h5 --set run.duration=31
    ;;
  *) echo "unknown case $case_name"; exit 2 ;;
esac
exit $fail
