#!/usr/bin/env bash
# Command-line tests of vibro: usage errors, bad scenes, overwrite protection, help, version.
# usage: cli_test.sh VIBRO CASE
set -u
vibro=$1
case_name=$2
source "$(dirname "$0")/lib.sh" cli
expect_no_files() { # nothing but our own files in the directory
  local extra
  extra=$(ls -A | grep -vE '^(out.txt|err.txt|.*\.cfg)$' || true)
  if [ -n "$extra" ]; then echo "FAIL: files were written: $extra"; fail=1; fi
}
start_long_sweep() { # a one-point cg sweep far from its end in the background: its pid in spid,
  # returned once its point (pid in child) is a running 'vibro run', i.e. its results file exists
  cat > sw.cfg <<'CFG'
engine = "cg";
run = { label = "sw"; duration = 1e6; sample_dt = 1.0; };
cg = { N = 400; phi = 0.3; };
CFG
  "$vibro" sweep sw.cfg --vary cg.phi=0.3 -o sw.h5 > out.txt 2> err.txt &
  spid=$!
  child=""
  wait_for $spid 'child=$(pgrep -P $spid); [ -n "$child" ]'
  wait_for $spid 'ls sw.h5.runs/*/sw.h5.tmp-* > /dev/null 2>&1'
}

case "$case_name" in
  version)
    expect_status 0 "$vibro" --version
    expect_out "vibro 0."
    ;;
  usage)
    expect_status 2 "$vibro"
    expect_err "usage: vibro <command>"
    expect_status 2 "$vibro" frobnicate
    expect_err "'frobnicate' is not a vibro command"
    expect_status 0 "$vibro" --help
    expect_out "run SCENE"
    for sub in run demo help theory sweep; do
      expect_status 0 "$vibro" $sub --help
      expect_out "usage: vibro $sub"
    done
    expect_status 2 "$vibro" run
    expect_err "missing SCENE file"
    expect_status 2 "$vibro" run a.cfg b.cfg
    expect_status 2 "$vibro" run --bogus x.cfg
    expect_err "--bogus"
    ;;
  small_things)
    # a usage error: the usage lines and where the help is, not the whole help
    expect_status 2 "$vibro" run
    expect_err "see 'vibro run --help'"
    [ "$(wc -l < err.txt)" -le 4 ] || { echo "FAIL: a usage error printed $(wc -l < err.txt) lines"; cat err.txt; fail=1; }
    grep -q -- "--print-scene    print" err.txt && { echo "FAIL: a usage error printed the whole help"; fail=1; }
    expect_status 2 "$vibro" frobnicate
    expect_err "see 'vibro --help'"
    # vibro help CMD is vibro CMD --help
    for sub in run render theory sweep syncmap demo; do
      "$vibro" help $sub > a.txt 2>&1; "$vibro" $sub --help > b.txt 2>&1
      cmp -s a.txt b.txt || { echo "FAIL: 'vibro help $sub' differs from 'vibro $sub --help'"; fail=1; }
    done
    # --quiet: nothing on stderr after a good run; --verbose brings the summary line back
    cat > q.cfg <<'CFG'
engine = "cg";
run = { label = "q"; duration = 20.0; seed = 2; };
cg = { N = 200; phi = 0.3; };
output = { hdf5 = "q.h5"; trajectory = true; frame_dt = 10.0; };
CFG
    expect_status 0 "$vibro" run q.cfg --quiet --json
    [ -s err.txt ] && { echo "FAIL: --quiet printed on stderr:"; cat err.txt; fail=1; }
    expect_status 0 "$vibro" run q.cfg --quiet --verbose --force --json
    expect_err "cg q: t = 20"
    cp out.txt cg.json
    # started by mpirun without sweep --mpi: refused before any work, with the remedy
    expect_status 2 env OMPI_COMM_WORLD_SIZE=4 "$vibro" run q.cfg --force
    expect_err "one of 4 MPI ranks"
    expect_err "mpirun -np 4 vibro sweep SCENE --vary KEY=... --mpi"
    expect_status 2 env PMI_SIZE=2 "$vibro" theory --phi 0.3
    expect_err "one of 2 MPI ranks"
    expect_status 0 env OMPI_COMM_WORLD_SIZE=1 "$vibro" theory --phi 0.3
    # a sweep table carries units, as the run files do
    printf 'engine = "cg";\nrun = { label = "sw"; duration = 10.0; };\ncg = { N = 100; phi = 0.3; };\n' > sw.cfg
    expect_status 0 "$vibro" sweep sw.cfg --vary cg.phi=0.2,0.3 --vary cg.tau_s=inf,12.5 -o sw.h5 --quiet --json -j 1
    cp out.txt sweep.json
    /usr/bin/python3 - <<'PY' || fail=1
import h5py
g = h5py.File("sw.h5", "r")["tables/sweep"]
missing = [k for k in g if "unit" not in g[k].attrs]
assert not missing, "FAIL: sweep columns without a unit: %s" % missing
assert g["T_ss"].attrs["unit"] == "m sigma^2/tau-hat^2" and g["cg.tau_s"].attrs["unit"] == "tau-hat", dict(g["cg.tau_s"].attrs)
PY
    # every key --json emits is documented in vibro help json
    printf 'engine = "dem";\nrun = { label = "d"; duration = 1.0; };\ndem = { N = 40; E = 1e8; phase = true; };\n' > d.cfg
    "$vibro" run d.cfg --quiet --json --set output.hdf5=d.h5 > dem.json 2> /dev/null
    "$vibro" theory --phi 0.3 --json > theory.json 2> /dev/null
    "$vibro" theory --phi 0.1:0.3:0.1 --json > theory_grid.json 2> /dev/null
    "$vibro" render q.h5 --set output.png=fr/f --json --quiet > render.json 2> render.err
    "$vibro" syncmap --A 0.1 --h 1.6 --grains 4 --periods 2 --json --quiet > syncmap.json 2> /dev/null
    "$vibro" help json > json_help.txt
    "$vibro" help keys > json_keys.txt
    /usr/bin/python3 "$(dirname "$0")/json_documented.py" json_help.txt --keys json_keys.txt cg.json dem.json theory.json theory_grid.json render.json sweep.json syncmap.json || fail=1
    /usr/bin/python3 - cg.json dem.json render.json <<'PY' || fail=1
import json, sys
bad = []
for f in sys.argv[1:]:
    o = json.loads(open(f).read())
    h5 = {"cg.json": "q.h5", "dem.json": "d.h5"}.get(f)
    if h5:  # /results holds every scalar of the summary
        import h5py
        attrs = h5py.File(h5, "r")["results"].attrs
        for k, v in o.items():
            if k != "hdf5" and not isinstance(v, (dict, list)) and k not in attrs:
                bad.append("%s: %s missing in %s /results" % (f, k, h5))
    if f == "render.json":
        assert o["status"] == "ok", o
        assert o["frames"] == 3, o
if bad:
    print("FAIL: /results lacks keys the JSON summary has:", ", ".join(bad))
    sys.exit(1)
PY
    ;;
  help_topics)
    for t in scene json output units exit keys; do expect_status 0 "$vibro" help $t; done
    # the hidden topic keys lists exactly the keys that help scene documents
    "$vibro" help keys | grep -v '^engine$' | sort > keys.txt
    "$vibro" help scene | sed -n 's/^  \([a-z]*\.[a-z_A-Z0-9]*\) .*/\1/p' | sort > doc_keys.txt
    cmp -s keys.txt doc_keys.txt || { echo "FAIL: 'vibro help keys' and 'vibro help scene' differ:"; diff keys.txt doc_keys.txt; fail=1; }
    "$vibro" help scene > scene_help.txt
    # every key named in the issue tracker's list is documented
    for k in cg.N cg.phi cg.alpha cg.delta cg.gamma cg.tau_s cg.seed dem.N dem.phi dem.h dem.A dem.f \
             dem.E dem.nu dem.e_gg dem.e_gw dem.mu_gg dem.mu_gw dem.dt_per_tc run.duration run.seed; do
      grep -q "^  $k " scene_help.txt || { echo "FAIL: 'vibro help scene' lacks $k"; fail=1; }
    done
    rm -f scene_help.txt
    expect_status 2 "$vibro" help nonsense
    ;;
  bad_scene)
    cat > bad.cfg <<'CFG'
engine = "dem";
run = { duration = 50.0; };
dem = { N = 500; phi = 0.3; h = 2.4; A = -0.1; mu_gw = 0.3; restitution = 0.9; };
output = { hdf5 = "res.h5"; };
CFG
    expect_status 2 "$vibro" run bad.cfg -o outdir
    expect_err "bad.cfg:3: dem.h = 2.4: must be a number in (1, 2) (unit: sigma)"
    expect_err "dem.A = -0.1: must be a number in [0, 1] (unit: sigma)"
    expect_err "dem.restitution: unknown key"
    expect_err "3 errors in scene bad.cfg; nothing was run or written"
    [ -e outdir ] && { echo "FAIL: output directory created"; fail=1; }
    expect_no_files
    ;;
  bad_set)
    printf 'engine = "cg";\ncg = { N = 100; };\n' > ok.cfg
    expect_status 2 "$vibro" run ok.cfg --set cg.alpha=1.5 --set cg.tau=3 --set cg.N=abc
    expect_err "--set cg.alpha = 1.5: must be a number in [0, 1] (dimensionless)"
    expect_err "--set cg.tau: unknown key; did you mean 'cg.tau_s'?"
    expect_err "--set cg.N = abc: must be an integer"
    expect_no_files
    ;;
  syntax_error)
    printf 'engine = "cg";\ncg = { N = = 100; };\n' > syn.cfg
    expect_status 2 "$vibro" run syn.cfg
    expect_err "syn.cfg:2: syntax error"
    expect_status 2 "$vibro" run missing.cfg
    expect_err "missing.cfg: cannot open scene file"
    expect_no_files
    ;;
  print_scene)
    printf 'engine = "cg";\ncg = { N = 100; tau_s = 25.5; };\n' > ok.cfg
    expect_status 0 "$vibro" run ok.cfg --print-scene --set cg.phi=0.125
    expect_out "phi = 0.125;"
    expect_out "tau_s = 25.5;"
    cp out.txt resolved.cfg
    expect_status 0 "$vibro" run resolved.cfg --print-scene
    diff <(grep -v '^#' out.txt) <(grep -v '^#' resolved.cfg) >/dev/null || { echo "FAIL: resolved scene does not round-trip"; fail=1; }
    ;;
  no_overwrite)
    printf 'engine = "theory";\ntheory = { phi_min = 0.1; phi_max = 0.3; phi_step = 0.1; };\noutput = { hdf5 = "th.h5"; };\n' > th.cfg
    expect_status 0 "$vibro" run th.cfg --quiet
    [ -f th.h5 ] || { echo "FAIL: th.h5 not written"; fail=1; }
    # the same inode and the same bytes: neither replaced nor rewritten (no clock involved)
    before="$(stat -c %i th.h5) $(md5sum < th.h5)"
    expect_status 2 "$vibro" run th.cfg --quiet
    expect_err "th.h5: output exists; use --force to overwrite it"
    [ "$(stat -c %i th.h5) $(md5sum < th.h5)" = "$before" ] || { echo "FAIL: th.h5 changed without --force"; fail=1; }
    expect_status 0 "$vibro" run th.cfg --quiet --force
    ls | grep -q 'tmp-' && { echo "FAIL: temporary file left behind"; fail=1; }
    ;;
  json_summary)
    printf 'engine = "theory";\ntheory = { phi_min = 0.1; phi_max = 0.3; phi_step = 0.1; };\noutput = { hdf5 = "none"; };\n' > th.cfg
    expect_status 0 "$vibro" run th.cfg --json --quiet
    for k in '"engine":"theory"' '"status":"ok"' '"wall_s":' '"phi_c_mfp":'; do expect_out "$k"; done
    [ "$(wc -l < out.txt)" -eq 1 ] || { echo "FAIL: JSON summary is not one line"; fail=1; }
    expect_no_files
    ;;
  sigint_movie)
    # Ctrl-C during a movie: exit 130, a playable MP4 with the frames produced, a valid HDF5 file
    cat > long.cfg <<'CFG'
engine = "cg";
run = { duration = 1e5; sample_dt = 1.0; label = "long"; };
cg = { N = 1000; phi = 0.3; T0 = 0.05; };
output = { mp4 = "long.mp4"; frame_dt = 0.5; fps = 25.0; };
render = { width = 320; height = 240; };
CFG
    # SIGINT once the movie is being written (frame 0 is pushed before the engine first advances)
    signal_when INT '[ -e long.mp4.part ]' "$vibro" run long.cfg
    [ $st -eq 130 ] || { echo "FAIL: exit status $st after SIGINT, expected 130"; cat err.txt; fail=1; }
    expect_err "interrupted; saving what was produced"
    [ -f long.mp4 ] || { echo "FAIL: long.mp4 missing after SIGINT"; fail=1; }
    [ -f long.h5 ] || { echo "FAIL: long.h5 missing after SIGINT"; fail=1; }
    ls | grep -q 'tmp-\|\.part' && { echo "FAIL: temporary file left behind"; ls; fail=1; }
    nf=$(ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames -of csv=p=0 long.mp4)
    [ "${nf:-0}" -ge 1 ] 2>/dev/null || { echo "FAIL: long.mp4 does not decode (frames: '$nf')"; fail=1; }
    h5dump -a /results/status long.h5 | grep -q '"interrupted"' || { echo "FAIL: /results/status is not interrupted"; h5dump -A long.h5 | head -40; fail=1; }
    h5dump -d /timeseries/T long.h5 > /dev/null || { echo "FAIL: /timeseries/T unreadable"; fail=1; }
    h5dump -a /state/at long.h5 | grep -q '"interruption"' || { echo "FAIL: /state/at is not interruption"; fail=1; }
    ;;
  two_engine_movie)
    # one side-by-side movie of a cg panel and a dem panel, both cooling (energy colouring on a
    # fixed range): the movie has duration / frame_dt + 1 frames and both halves darken
    cat > dem_panel.cfg <<'CFG'
engine = "dem";
run = { duration = 20.0; sample_dt = 0.25; seed = 3; };
dem = { N = 150; phi = 0.05; E = 2e8; v0 = 0.7; phase = false; };
CFG
    cat > movie.cfg <<'CFG'
engine = "cg";
run = { duration = 20.0; sample_dt = 0.5; label = "both"; seed = 5; };
cg = { N = 300; phi = 0.03; gamma = 0.2; T0 = 0.05; };
output = { mp4 = "both.mp4"; still = "both.png"; still_t = 10.0; frame_dt = 1.0; fps = 10.0; crf = 18; };
render = { colour = "energy"; scale = "log"; cmin = 1e-5; cmax = 0.5; width = 640; height = 320; overlay = false; };
panels = ( { name = "cg_part"; label = "cg"; },
           { name = "dem_part"; label = "dem"; scene = "dem_panel.cfg"; } );
CFG
    expect_status 0 "$vibro" run movie.cfg --quiet
    for f in both.mp4 both.png both.h5 cg_part.h5 dem_part.h5; do [ -f $f ] || { echo "FAIL: $f missing"; fail=1; }; done
    still=$(ffprobe -v error -show_entries stream=width,height,codec_name -of csv=p=0 both.png)
    [ "$still" = "png,640,320" ] || { echo "FAIL: still both.png is '$still', expected png,640,320"; fail=1; }
    nf=$(ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames -of csv=p=0 both.mp4)
    [ "$nf" = "21" ] || { echo "FAIL: both.mp4 has '$nf' frames, expected 21"; fail=1; }
    size=$(ffprobe -v error -select_streams v:0 -show_entries stream=width,height -of csv=p=0 both.mp4)
    [ "$size" = "640,320" ] || { echo "FAIL: both.mp4 is $size, expected 640,320"; fail=1; }
    # mean luma of each half of every frame, as one byte per frame (ffmpeg scales each half to 1x1)
    for half in 0 1; do
      ffmpeg -v error -i both.mp4 -vf "crop=iw/2:ih:$half*iw/2:0,scale=1:1:flags=area" -f rawvideo -pix_fmt gray - > luma$half.bin
      first=$(od -An -tu1 -N1 luma$half.bin | tr -d ' ')
      last=$(od -An -tu1 -j20 -N1 luma$half.bin | tr -d ' ')
      [ "$last" -lt "$first" ] || { echo "FAIL: panel $half does not darken: first luma $first, last $last"; fail=1; }
    done
    rm -f luma0.bin luma1.bin
    ;;
  sweep_mpi)
    # the same sweep run by one process and by two MPI ranks (points dealt out, summaries
    # gathered over MPI): every column of the table but the timings is identical
    cat > sw.cfg <<'CFG'
engine = "cg";
run = { label = "swt"; duration = 40.0; sample_dt = 1.0; };
cg = { N = 400; phi = 0.3; alpha = 0.95; delta = 0.025; gamma = 0.01; T0 = 0.05; };
CFG
    export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMPI_MCA_rmaps_base_oversubscribe=1
    expect_status 0 "$vibro" sweep sw.cfg --vary cg.phi=0.2,0.35,0.5 --seeds 2 -j 2 -o plain.h5 --quiet
    expect_status 0 mpirun -np 2 "$vibro" sweep sw.cfg --vary cg.phi=0.2,0.35,0.5 --seeds 2 -j 1 -o mpi.h5 --mpi
    expect_err "6 points of sw.cfg over 2 MPI ranks"
    expect_err "(rank 1)"
    expect_err "6 ok, 0 failed of 6 points"
    [ -d mpi.h5.runs ] && { echo "FAIL: mpi.h5.runs left behind"; fail=1; }
    for col in point seed status cg.phi T_ss T_ss_err absorbing collisions events T_final pressure; do
      a=$(h5dump -d "/tables/sweep/$col" plain.h5 | grep -v '^HDF5\|FILE')
      b=$(h5dump -d "/tables/sweep/$col" mpi.h5 | grep -v '^HDF5\|FILE')
      [ -n "$a" ] && [ "$a" = "$b" ] || { echo "FAIL: column $col differs or is missing"; echo "$a"; echo "$b"; fail=1; }
    done
    n=$(h5dump -d /tables/sweep/point mpi.h5 | grep -c 'DATASPACE  SIMPLE { ( 6 )')
    [ "$n" = 1 ] || { echo "FAIL: the MPI table does not hold 6 rows"; fail=1; }
    ;;
  resume)
    # Ctrl-C, then --resume: the resumed run's file holds the same time series, results and
    # final state, bit for bit (h5diff without tolerance), as a run that was never stopped.
    # The signals follow the runs' progress: each is sent once the run has written a periodic
    # checkpoint file (run.checkpoint_every), in a run far longer than it will last; the resumed
    # and the straight runs then end at one duration D past both checkpoints (the engine's
    # trajectory does not depend on where a run is stopped or how it is chunked)
    cat > long.cfg <<'CFG'
engine = "cg";
run = { duration = 1e5; sample_dt = 1.0; seed = 5; label = "long"; checkpoint_every = 0.05; };
cg = { N = 2000; phi = 0.3; alpha = 0.95; delta = 0.025; gamma = 0.01; tau_s = 3.7; T0 = 0.02; };
CFG
    ck_t() { h5dump -m '%.17g' -a /checkpoint/t "$1" | sed -n 's/.*(0): \([0-9.e+]*\).*/\1/p'; }
    signal_when INT '[ -e stopped/long.h5.checkpoint.h5 ]' "$vibro" run long.cfg --quiet -o stopped
    [ $st -eq 130 ] || { echo "FAIL: exit status $st after SIGINT, expected 130"; cat err.txt; fail=1; }
    h5dump -a /checkpoint/at stopped/long.h5 | grep -q '"interruption"' || { echo "FAIL: no /checkpoint after SIGINT"; fail=1; }
    t1=$(ck_t stopped/long.h5)
    # killed outright (SIGKILL: no handler runs): the periodic checkpoint file resumes it, and
    # the run that ends removes it
    signal_when KILL '[ -e killed/long.h5.checkpoint.h5 ]' "$vibro" run long.cfg --quiet -o killed
    [ -f killed/long.h5.checkpoint.h5 ] || { echo "FAIL: no periodic checkpoint file"; ls killed; fail=1; }
    t2=$(ck_t killed/long.h5.checkpoint.h5)
    D=$(awk -v a="$t1" -v b="$t2" 'BEGIN { m = a > b ? a : b; printf "%d", m + 100 }')
    [ -n "$t1" ] && [ -n "$t2" ] || { echo "FAIL: checkpoint times '$t1' '$t2'"; fail=1; }
    expect_status 0 "$vibro" run --resume stopped/long.h5 -o stopped --quiet --json --set run.duration=$D
    expect_out '"resumed_from":"stopped/long.h5"'
    expect_out '"status":"ok"'
    expect_status 0 "$vibro" run long.cfg --quiet -o straight --set run.duration=$D
    for obj in /timeseries/t /timeseries/T /timeseries/sync_fraction /timeseries/collisions /state/x /state/vy /state/since; do
      h5diff stopped/long.h5 straight/long.h5 $obj $obj > /dev/null || { echo "FAIL: $obj differs between the resumed and the straight run"; fail=1; }
    done
    for a in T_ss T_ss_err pressure collisions; do
      x=$(h5dump -m '%.17g' -a /results/$a stopped/long.h5 | grep -A1 'DATA' | tail -1); y=$(h5dump -m '%.17g' -a /results/$a straight/long.h5 | grep -A1 'DATA' | tail -1)
      [ -n "$x" ] && [ "$x" = "$y" ] || { echo "FAIL: /results/$a: resumed '$x', straight '$y'"; fail=1; }
    done
    expect_status 0 "$vibro" run --resume killed/long.h5.checkpoint.h5 -o killed --quiet --set run.duration=$D
    [ -f killed/long.h5.checkpoint.h5 ] && { echo "FAIL: the checkpoint file is left after the run ended"; fail=1; }
    ls killed | grep -q 'tmp-' && { echo "FAIL: the killed run's temporary file is left after the resumed run"; ls killed; fail=1; }
    for obj in /timeseries/T /timeseries/collisions /state/x; do
      h5diff killed/long.h5 straight/long.h5 $obj $obj > /dev/null || { echo "FAIL: $obj differs between the run resumed after SIGKILL and the straight run"; fail=1; }
    done
    # extend a finished DEM run (output.checkpoint), resumed on two threads
    cat > dem.cfg <<'CFG'
engine = "dem";
run = { duration = 6.0; sample_dt = 0.25; seed = 3; label = "d"; };
dem = { N = 300; phi = 0.5; A = 0.121; E = 1e8; phase = true; };
CFG
    expect_status 0 "$vibro" run dem.cfg --quiet -o short --set run.duration=2.3 --set output.checkpoint=true
    expect_status 0 "$vibro" run --resume short/d.h5 -o short --quiet --set run.duration=6 --set run.threads=2
    expect_status 0 "$vibro" run dem.cfg --quiet -o full
    for obj in /timeseries/T /timeseries/coll_rate /state/z /state/wx; do
      h5diff short/d.h5 full/d.h5 $obj $obj > /dev/null || { echo "FAIL: $obj differs between the extended and the straight DEM run"; fail=1; }
    done
    # refusals, each naming what is wrong, with nothing written
    cp full/d.h5 plain.h5
    expect_status 2 "$vibro" run --resume plain.h5 -o r1
    expect_err "no /checkpoint in it"
    expect_status 2 "$vibro" run --resume short/d.h5 -o r2 --set dem.A=0.2
    expect_err "--set dem.A: a resumed run keeps the scene of its checkpoint"
    expect_status 2 "$vibro" run --resume short/d.h5 -o r3
    expect_err "the checkpoint of short/d.h5 is at t = 6"
    expect_status 2 "$vibro" run --resume missing.h5
    expect_err "--resume missing.h5: No such file or directory"
    expect_status 2 "$vibro" run dem.cfg --resume short/d.h5
    expect_err "takes no SCENE file"
    for d in r1 r2 r3; do [ -e $d ] && { echo "FAIL: $d was created by a refused resume"; fail=1; }; done
    ;;
  failure_state)
    # a DEM step that fails: exit 1, the file kept with status "failed" and /state holding every
    # grain at the last good checkpoint, whose time the message names; a cg run that ends normally
    # has its final state in /state too. The failure: soft elastic grains (E = 1e6 Pa, e = 1)
    # between plates moving at up to 2 pi A = 6.3 sigma f. Validation allows for the start's
    # fastest plate impact (at rest, plus the fall and the plate's speed: a head-on Hertz overlap
    # of 0.164 sigma < max_overlap = 0.17); a grain the floor throws at the ceiling then meets it
    # faster (its overlap reaches 0.2 sigma at t = 0.2 periods), which only the run's guard sees.
    cat > df.cfg <<'CFG'
engine = "dem";
run = { label = "dfail"; duration = 5.0; sample_dt = 0.25; seed = 3; };
dem = { N = 200; phi = 0.2; A = 1.0; e_gw = 1.0; e_gg = 1.0; v0 = 0.0; max_overlap = 0.17; E = 1e6; phase = false; };
CFG
    expect_status 1 "$vibro" run df.cfg --quiet
    expect_err "state restored to the last good checkpoint at t = "
    h5dump -a /results/status dfail.h5 | grep -q '"failed"' || { echo "FAIL: /results/status is not failed"; fail=1; }
    h5dump -a /state/at dfail.h5 | grep -q '"last good checkpoint before the failure"' || { echo "FAIL: /state/at"; fail=1; }
    for c in x y z vx vy vz wx wy wz; do
      h5dump -H -d /state/$c dfail.h5 | grep -q 'SIMPLE { ( 200 )' || { echo "FAIL: /state/$c does not hold 200 grains"; fail=1; }
    done
    tck=$(sed -n 's/.*last good checkpoint at t = \([0-9.]*\) periods.*/\1/p' err.txt | head -1)
    tst=$(h5dump -a /state/t dfail.h5 | sed -n 's/.*(0): \(.*\)/\1/p')
    awk -v a="$tck" -v b="$tst" 'BEGIN { exit !(a != "" && b != "" && (a - b < 1e-6 && b - a < 1e-6)) }' \
      || { echo "FAIL: /state/t = '$tst' is not the checkpoint time '$tck'"; fail=1; }
    cat > c.cfg <<'CFG'
engine = "cg";
run = { label = "cend"; duration = 20.0; sample_dt = 1.0; };
cg = { N = 300; phi = 0.3; };
CFG
    expect_status 0 "$vibro" run c.cfg --quiet
    h5dump -a /state/at cend.h5 | grep -q '"end of run"' || { echo "FAIL: cg /state/at"; fail=1; }
    h5dump -a /state/t cend.h5 | grep -q '(0): 20$' || { echo "FAIL: cg /state/t is not 20"; h5dump -a /state/t cend.h5; fail=1; }
    h5dump -H -d /state/since cend.h5 | grep -q 'SIMPLE { ( 300 )' || { echo "FAIL: cg /state/since"; fail=1; }
    ;;
  startup_signal)
    # SIGTERM while the cg engine builds its initial state (the signal as soon as the temporary
    # results file exists, i.e. before the engine does): exit 130, no crash, a results file that
    # says the run stopped in start-up and has no /checkpoint (there was no state to save)
    printf 'engine = "cg";\nrun = { duration = 100.0; seed = 1; };\ncg = { N = 100000; phi = 0.5; };\noutput = { hdf5 = "big.h5"; };\n' > in.cfg
    signal_when TERM 'ls big.h5.tmp-* > /dev/null 2>&1' "$vibro" run in.cfg --quiet --json
    [ $st -eq 130 ] || { echo "FAIL: exit status $st after SIGTERM in start-up, expected 130"; cat err.txt; fail=1; }
    expect_err "interrupted during start-up, before the engine existed: no state and no /checkpoint"
    expect_out '"status":"interrupted"'
    expect_out '"stopped_in":"start-up"'
    [ -f big.h5 ] || { echo "FAIL: big.h5 missing"; ls; fail=1; }
    ls | grep -q 'tmp-' && { echo "FAIL: temporary file left behind"; ls; fail=1; }
    h5dump -a /results/status big.h5 | grep -q '"interrupted"' || { echo "FAIL: /results/status is not interrupted"; fail=1; }
    h5dump -a /results/stopped_in big.h5 | grep -q 'start-up' || { echo "FAIL: /results/stopped_in does not say start-up"; fail=1; }
    h5dump -g /checkpoint big.h5 > /dev/null 2>&1 && { echo "FAIL: a /checkpoint without an engine state"; fail=1; }
    ;;
  sweep_crash)
    # a point that dies of a signal is a failed point, named with its signal, also when the sweep
    # is being interrupted: the sweep is stopped (SIGSTOP), its child killed with SIGSEGV, then the
    # sweep gets SIGTERM and goes on (SIGCONT), so it reaps the crashed child while stopping
    # (a sanitizer build would catch the SIGSEGV and exit or abort instead of dying of it)
    export ASAN_OPTIONS="${ASAN_OPTIONS:+$ASAN_OPTIONS:}handle_segv=0"
    start_long_sweep
    kill -STOP $spid; kill -SEGV $child
    wait_for $child '[ "$(ps -o stat= -p $child | cut -c1)" = Z ]'
    kill -TERM $spid; kill -CONT $spid
    wait $spid
    st=$?
    [ $st -eq 130 ] || { echo "FAIL: sweep exit status $st, expected 130"; cat err.txt; fail=1; }
    expect_err "point 0 crashed: killed by signal 11 (SIGSEGV)"
    expect_err "0 ok, 1 failed, interrupted, of 1 points"
    ;;
  sweep_suspend)
    # Ctrl-Z (SIGTSTP) on a sweep stops its running point too, though the point runs in a
    # process group of its own, and SIGCONT continues both; then SIGTERM ends the sweep as an
    # interrupted one. Each state is polled (ps), never waited for by a fixed delay.
    start_long_sweep
    state() { ps -o stat= -p "$1" | cut -c1; }
    kill -TSTP $spid
    # (each wait also ends if the process ends, or for the point, once it is a zombie)
    wait_for $spid '[ "$(state $spid)" = T ]'
    [ "$(state $spid)" = T ] || { echo "FAIL: the sweep did not stop on SIGTSTP (state $(state $spid))"; fail=1; }
    wait_for $child 'case "$(state $child)" in T|Z|"") true ;; *) false ;; esac'
    [ "$(state $child)" = T ] || { echo "FAIL: the running point did not stop with the sweep (state $(state $child))"; fail=1; }
    kill -CONT $spid
    wait_for $spid '[ "$(state $spid)" != T ]'
    wait_for $child '[ "$(state $child)" != T ]'
    case "$(state $child)" in T|Z|"") echo "FAIL: the running point was not continued with the sweep (state $(state $child))"; fail=1 ;; esac
    kill -TERM $spid
    wait $spid
    st=$?
    [ $st -eq 130 ] || { echo "FAIL: sweep exit status $st after SIGTERM, expected 130"; cat err.txt; fail=1; }
    expect_err "suspended (1 running point stopped)"
    expect_err "continued"
    expect_err "0 ok, 0 failed, interrupted, of 1 points"
    ;;
  full_disk)
    # the results file cannot be written whole (a file size limit: writes fail with EFBIG, as on
    # a full disk): exit 1, status "failed" in the JSON, no crash, and the temporary file kept and named
    printf 'engine = "cg";\nrun = { duration = 4000.0; sample_dt = 1.0; seed = 1; };\ncg = { N = 300; phi = 0.3; };\noutput = { hdf5 = "r.h5"; };\n' > in.cfg
    (trap '' XFSZ; ulimit -f 64; exec "$vibro" run in.cfg --quiet --json) > out.txt 2> err.txt
    st=$?
    [ $st -eq 1 ] || { echo "FAIL: exit status $st on a full disk, expected 1"; cat err.txt; fail=1; }
    expect_out '"status":"failed"'
    expect_err "r.h5: error writing the HDF5 file (disk full? file size limit?); not moved into place, the temporary file r.h5.tmp-"
    tmp=$(sed -n 's/.*the temporary file \(r\.h5\.tmp-[0-9]*\) is kept.*/\1/p' err.txt | head -1)
    [ -n "$tmp" ] && [ -s "$tmp" ] || { echo "FAIL: the temporary file '$tmp' named is not there"; ls -l; fail=1; }
    [ -e r.h5 ] && { echo "FAIL: r.h5 in place after a failed write"; fail=1; }
    ;;
  dem_startup_signal)
    # Ctrl-C or SIGTERM while the DEM builds its initial state stops the build, as in cg: exit
    # 130, no crash, a results file "interrupted" that says the run stopped in start-up and has no
    # /checkpoint (no state existed), nothing temporary left. Before, the placement and the damping
    # calibration ran to their end first (the engine then saved its state as built, t = 0).
    startup_stopped() { # WHAT OUTPUT: the checks after a signal in start-up
      [ $st -eq 130 ] || { echo "FAIL: $1: exit status $st after a signal in DEM start-up, expected 130"; cat err.txt; fail=1; }
      expect_err "interrupted during start-up, before the engine existed: no state and no /checkpoint"
      expect_out '"status":"interrupted"'
      expect_out '"stopped_in":"start-up"'
      [ -f $2 ] || { echo "FAIL: $1: $2 missing"; ls; fail=1; }
      ls | grep -q 'tmp-' && { echo "FAIL: $1: temporary file left behind"; ls; fail=1; }
      h5dump -a /results/status $2 | grep -q '"interrupted"' || { echo "FAIL: $1: /results/status is not interrupted"; fail=1; }
      h5dump -a /results/stopped_in $2 | grep -q 'start-up' || { echo "FAIL: $1: /results/stopped_in does not say start-up"; fail=1; }
      h5dump -g /checkpoint $2 > /dev/null 2>&1 && { echo "FAIL: $1: a /checkpoint without an engine state"; fail=1; }
    }
    # (a) SIGINT in the placement of 2e5 grains (about a second), sent at its first progress line
    # (a tenth placed): the placement stops there, it never reports its last tenth
    printf 'engine = "dem";\nrun = { duration = 0.001; sample_dt = 0.001; seed = 1; threads = 1; };\ndem = { N = 200000; phi = 0.3; phase = false; };\noutput = { hdf5 = "big.h5"; };\n' > d.cfg
    signal_when INT 'grep -q "DEM start-up: placed 20000 of 200000 grains" err.txt' "$vibro" run d.cfg --verbose --json
    startup_stopped placement big.h5
    grep -q "placed 180000 of 200000" err.txt && { echo "FAIL: the placement ran on after SIGINT"; cat err.txt; fail=1; }
    # (b) SIGTERM in the damping calibration of a step of t_c / 1e5 (about 20 s: millions of
    # steps per calibration impact), sent when the run says it starts up
    printf 'engine = "dem";\nrun = { duration = 1e-6; sample_dt = 1e-6; seed = 1; threads = 1; };\ndem = { N = 20; phi = 0.3; phase = false; dt_per_tc = 1e5; };\noutput = { hdf5 = "cal.h5"; };\n' > c.cfg
    signal_when TERM 'grep -q "start-up: placing 20 grains and calibrating the damping" err.txt' "$vibro" run c.cfg --verbose --json
    startup_stopped calibration cal.h5
    # (c) SIGINT while --resume rebuilds the engine (the restore places and calibrates as a new
    # cell does before it loads the snapshot): exit 130 and no continuation written, so the file
    # resumed from, which the continuation would replace, keeps its checkpoint; it resumes after
    rm -f big.h5
    expect_status 0 "$vibro" run d.cfg --quiet --set output.checkpoint=true
    cp big.h5 before.h5
    signal_when INT 'grep -q "DEM start-up: placed 20000 of 200000 grains" err.txt' "$vibro" run --resume big.h5 --set run.duration=0.002 --verbose --json
    [ $st -eq 130 ] || { echo "FAIL: exit status $st after SIGINT in the restore, expected 130"; cat err.txt; fail=1; }
    expect_err "interrupted while the engine was restored from the checkpoint: no continuation written; the file resumed from is left as it was"
    expect_out '"status":"interrupted"'
    cmp -s big.h5 before.h5 || { echo "FAIL: the file resumed from changed after SIGINT in the restore"; fail=1; }
    ls | grep -q 'tmp-' && { echo "FAIL: temporary file left behind after SIGINT in the restore"; ls; fail=1; }
    expect_status 0 "$vibro" run --resume big.h5 --set run.duration=0.002 --quiet
    # (t_end: the first step at or after 0.002 periods; the first run ended at 0.00102)
    te=$(h5dump -a /results/t_end big.h5 | sed -n 's/.*(0): \(.*\)/\1/p')
    awk -v t="$te" 'BEGIN { exit !(t >= 0.002 && t < 0.0021) }' || { echo "FAIL: the resume after the interrupted one ended at t = '$te', not 0.002"; fail=1; }
    ;;
  movie_write_failure)
    # a frame of the movie cannot be written (a file size limit: writes fail with EFBIG, as on a
    # full disk) in the middle of the run: exit 1, status "failed", and the frames written so far
    # kept in m.mp4.part, which the message names (before, the partial movie was deleted)
    printf 'engine = "cg";\nrun = { duration = 1e5; sample_dt = 1.0; seed = 1; };\ncg = { N = 2000; phi = 0.3; };\noutput = { hdf5 = "none"; mp4 = "m.mp4"; frame_dt = 0.5; };\nrender = { width = 320; height = 240; };\n' > mv.cfg
    (trap '' XFSZ; ulimit -f 100; exec "$vibro" run mv.cfg --quiet --json) > out.txt 2> err.txt
    st=$?
    [ $st -eq 1 ] || { echo "FAIL: exit status $st after a failed frame write, expected 1"; cat err.txt; fail=1; }
    expect_out '"status":"failed"'
    expect_err "mp4 m.mp4: writing a packet failed: File too large; the partial movie m.mp4.part is kept ("
    expect_err "frames encoded; not renamed to m.mp4)"
    [ -s m.mp4.part ] || { echo "FAIL: m.mp4.part was not kept"; ls -l; fail=1; }
    [ -e m.mp4 ] && { echo "FAIL: an incomplete m.mp4 was put in place"; fail=1; }
    ;;
  concurrent)
    # two runs on one output, both started before either wrote it: the one that ends second does
    # not replace the other's results; it fails (exit 1), keeps its temporary file and names it
    printf 'engine = "cg";\nrun = { duration = 1e6; sample_dt = 1.0; seed = 1; };\ncg = { N = 300; phi = 0.3; };\noutput = { hdf5 = "r.h5"; };\n' > in.cfg
    "$vibro" run in.cfg --quiet > outA.txt 2> errA.txt &
    a=$!
    wait_for $a 'ls r.h5.tmp-$a > /dev/null 2>&1'
    expect_status 0 "$vibro" run in.cfg --quiet --set run.duration=20
    kill -INT $a; wait $a; st=$?
    [ $st -eq 1 ] || { echo "FAIL: the second run to end exited $st, expected 1"; cat errA.txt; fail=1; }
    grep -qF "results file r.h5: a file of that name appeared during the run (another run?) and was not replaced (--force replaces it); this run's output is kept in r.h5.tmp-$a" errA.txt \
      || { echo "FAIL: no message naming the kept file"; cat errA.txt; fail=1; }
    [ -s r.h5.tmp-$a ] || { echo "FAIL: r.h5.tmp-$a not kept"; ls; fail=1; }
    h5dump -a /results/t_end r.h5 | grep -q '(0): 20$' || { echo "FAIL: r.h5 is not the first run's (t_end 20)"; fail=1; }
    # the same for a movie: the .part file stays
    printf 'engine = "cg";\nrun = { duration = 1e5; sample_dt = 1.0; seed = 1; };\ncg = { N = 200; phi = 0.3; };\noutput = { hdf5 = "none"; mp4 = "m.mp4"; frame_dt = 0.5; };\nrender = { width = 160; height = 120; };\n' > mv.cfg
    "$vibro" run mv.cfg --quiet > outA.txt 2> errA.txt &
    a=$!
    wait_for $a '[ -s m.mp4.part ]'
    mv m.mp4.part m.mp4.partA  # the other run below writes its own m.mp4.part
    expect_status 0 "$vibro" run mv.cfg --quiet --set run.duration=2
    before=$(md5sum < m.mp4)
    mv m.mp4.partA m.mp4.part
    kill -INT $a; wait $a; st=$?
    [ $st -eq 1 ] || { echo "FAIL: the second movie to end exited $st, expected 1"; cat errA.txt; fail=1; }
    expect_status 0 true
    grep -qF "mp4 m.mp4: a file of that name appeared during the run (another run?) and was not replaced (--force replaces it); this run's output is kept in m.mp4.part" errA.txt \
      || { echo "FAIL: no message naming the kept movie"; cat errA.txt; fail=1; }
    [ -s m.mp4.part ] || { echo "FAIL: m.mp4.part not kept"; ls; fail=1; }
    [ "$(md5sum < m.mp4)" = "$before" ] || { echo "FAIL: m.mp4 was replaced"; fail=1; }
    ;;
  png_sequence)
    # any existing frame of a PNG sequence blocks the run (not only frame 0), before anything runs
    printf 'engine = "cg";\nrun = { duration = 5.0; sample_dt = 1.0; seed = 1; };\ncg = { N = 200; phi = 0.3; };\noutput = { hdf5 = "none"; png = "f/r"; frame_dt = 0.5; };\nrender = { width = 160; height = 120; };\n' > p.cfg
    mkdir f; echo other > f/r_000005.png
    expect_status 2 "$vibro" run p.cfg --quiet
    expect_err 'output.png = "f/r": f/r_000005.png exists; use --force to overwrite the sequence'
    [ "$(ls f)" = r_000005.png ] || { echo "FAIL: frames written by a refused run"; ls f; fail=1; }
    # a frame that appears during the run is not replaced: the run fails naming the kept frame
    rm f/r_000005.png
    "$vibro" run p.cfg --quiet --set run.duration=1e5 > outA.txt 2> errA.txt &
    a=$!
    wait_for $a '[ -e f/r_000000.png ]'
    (set -o noclobber; for i in $(seq -f %06g 0 2000); do echo other 2> /dev/null > f/r_$i.png; done) 2> /dev/null
    wait $a; st=$?
    [ $st -eq 1 ] || { echo "FAIL: exit status $st, expected 1"; cat errA.txt; fail=1; }
    grep -q "png f/r_[0-9]*\.png: a file of that name appeared during the run (another run?) and was not replaced (--force replaces it); this run's output is kept in f/r_[0-9]*\.png\.tmp-$a" errA.txt \
      || { echo "FAIL: no message naming the kept frame"; cat errA.txt; fail=1; }
    k=$(sed -n "s/.*kept in \(f\/r_[0-9]*\.png\.tmp-$a\).*/\1/p" errA.txt | head -1)
    [ -n "$k" ] && [ -s "$k" ] || { echo "FAIL: the kept frame '$k' is not there"; fail=1; }
    n_other=$(grep -l '^other$' f/r_*.png | wc -l)
    [ "$n_other" -ge 1 ] || { echo "FAIL: the other writer's frames were replaced"; fail=1; }
    ;;
  output_dir)
    # an output path that is a directory is refused before running, also with --force (exit 2)
    printf 'engine = "cg";\nrun = { duration = 5.0; sample_dt = 1.0; seed = 1; };\ncg = { N = 200; phi = 0.3; };\noutput = { hdf5 = "r.h5"; };\n' > in.cfg
    mkdir r.h5
    expect_status 2 "$vibro" run in.cfg --quiet --force
    expect_err "r.h5: is a directory; an output must be a file name (also with --force)"
    [ -z "$(ls r.h5)" ] && ! ls | grep -q tmp- || { echo "FAIL: files written by a refused run"; ls -R; fail=1; }
    rmdir r.h5
    printf 'engine = "cg";\nrun = { duration = 5.0; sample_dt = 1.0; seed = 1; };\ncg = { N = 200; phi = 0.3; };\noutput = { hdf5 = "none"; mp4 = "m.mp4"; frame_dt = 1.0; };\nrender = { width = 160; height = 120; };\n' > mv.cfg
    mkdir m.mp4
    expect_status 2 "$vibro" run mv.cfg --quiet --force
    expect_err "m.mp4: is a directory; an output must be a file name (also with --force)"
    rmdir m.mp4
    # a directory that appears at the output path during a --force run: the results stay in the
    # temporary file, which the error names (exit 1)
    "$vibro" run in.cfg --quiet --force --set run.duration=1e6 > outA.txt 2> errA.txt &
    a=$!
    wait_for $a 'ls r.h5.tmp-$a > /dev/null 2>&1'
    mkdir r.h5
    kill -INT $a; wait $a; st=$?
    [ $st -eq 1 ] || { echo "FAIL: exit status $st, expected 1"; cat errA.txt; fail=1; }
    grep -qF "results file r.h5: is a directory, not replaced; this run's output is kept in r.h5.tmp-$a" errA.txt || { echo "FAIL: message"; cat errA.txt; fail=1; }
    h5dump -a /results/status r.h5.tmp-$a | grep -q '"interrupted"' || { echo "FAIL: r.h5.tmp-$a does not hold the results"; fail=1; }
    ;;
  resume_beside)
    # --resume odir/s.h5 without -o: the continuation replaces odir/s.h5 (not ./s.h5), and the
    # temporary files killed runs left in odir go
    printf 'engine = "cg";\nrun = { duration = 20.0; sample_dt = 1.0; seed = 2; label = "s"; };\ncg = { N = 300; phi = 0.3; };\noutput = { checkpoint = true; };\n' > s.cfg
    expect_status 0 "$vibro" run s.cfg --quiet -o odir
    dead=999999; while kill -0 $dead 2> /dev/null; do dead=$((dead + 1)); done
    echo stale > odir/s.h5.tmp-$dead
    expect_status 0 "$vibro" run --resume odir/s.h5 --set run.duration=40 --quiet
    [ -e s.h5 ] && { echo "FAIL: the continuation was written to ./s.h5"; fail=1; }
    h5dump -a /results/t_end odir/s.h5 | grep -q '(0): 40$' || { echo "FAIL: odir/s.h5 is not the continuation (t_end 40)"; fail=1; }
    [ -e odir/s.h5.tmp-$dead ] && { echo "FAIL: the stale temporary file in odir is left"; fail=1; }
    # the periodic checkpoint file X.checkpoint.h5 continues into X, beside it
    cp odir/s.h5 odir/s.h5.checkpoint.h5
    expect_status 0 "$vibro" run --resume odir/s.h5.checkpoint.h5 --set run.duration=60 --quiet --force
    h5dump -a /results/t_end odir/s.h5 | grep -q '(0): 60$' || { echo "FAIL: odir/s.h5 is not the continuation of the checkpoint file (t_end 60)"; fail=1; }
    [ -e s.h5 ] && { echo "FAIL: the continuation was written to ./s.h5"; fail=1; }
    ;;
  stop_absorbed)
    # run.stop_absorbed ends a DEM run once the absorbing criterion holds: the same T(t), sample
    # for sample, as the full run up to where it stopped, the same absorbing verdict and
    # t_absorbing; a run that is still active runs to run.duration and says it did not stop
    printf 'engine = "dem";\nrun = { label = "d"; duration = 60.0; };\ndem = { N = 60; E = 1e8; phi = 0.1; };\n' > d.cfg
    expect_status 0 "$vibro" run d.cfg --quiet --json --set output.hdf5=full.h5
    cp out.txt full.json
    expect_status 0 "$vibro" run d.cfg --quiet --json --set output.hdf5=stop.h5 --set run.stop_absorbed=true
    cp out.txt stop.json
    expect_status 0 "$vibro" run d.cfg --quiet --json --set output.hdf5=active.h5 --set run.stop_absorbed=true --set run.duration=3 --set dem.phi=0.4
    cp out.txt active.json
    /usr/bin/python3 - <<'PY' || fail=1
import json, h5py, numpy as np
full, stop, act = (json.load(open(f + ".json")) for f in ("full", "stop", "active"))
assert full["absorbing"] and stop["absorbing"], (full["absorbing"], stop["absorbing"])
assert "stopped_absorbing" not in full, full
assert stop["stopped_absorbing"] is True and 0 < stop["t_end"] < 60, stop
assert stop["t_absorbing"] == full["t_absorbing"], (stop["t_absorbing"], full["t_absorbing"])
# the criterion: T below dem.T_absorb for max(2 periods, 10 % of the run so far), checked at
# each of the 400 progress chunks (0.15 periods): stopped within one chunk of it holding
span = stop["t_end"] - stop["t_absorbing"]
assert max(2.0, 0.1 * stop["t_end"]) <= span <= max(2.0, 0.1 * stop["t_end"]) + 0.15 + 0.1, (span, stop["t_end"])
f, s = h5py.File("full.h5", "r"), h5py.File("stop.h5", "r")
n = len(s["timeseries/T"])
assert 0 < n < len(f["timeseries/T"]), (n, len(f["timeseries/T"]))
assert np.array_equal(f["timeseries/T"][:n], s["timeseries/T"][:]), "T(t) differs from the full run's"
assert s["results"].attrs["stopped_absorbing"] == 1 and s["results"].attrs["t_end"] == stop["t_end"]
assert act["stopped_absorbing"] is False and act["t_end"] == 3 and not act["absorbing"], act
PY
    ;;
  syncmap_contact)
    # --set dem.contact selects the DEM's contact law for the isolated grains too: a bad value is
    # refused (exit 2, nothing written); the two laws give different orbits (the jitter, a
    # continuous quantity, differs) and the map records which law made it
    expect_status 2 "$vibro" syncmap --A 0.14 --h 1.63 --grains 8 --periods 20 --set dem.contact=hertz -o bad.h5
    expect_err "dem.contact must be vibro or lammps"
    [ -e bad.h5 ] && { echo "FAIL: bad.h5 written"; fail=1; }
    for c in vibro lammps; do
      expect_status 0 "$vibro" syncmap --A 0.14 --h 1.63 --grains 8 --periods 20 -j 1 --quiet --set dem.contact=$c -o $c.h5
    done
    /usr/bin/python3 - <<'PY' || fail=1
import h5py
v, l = (h5py.File("%s.h5" % c, "r")["tables/syncmap"] for c in ("vibro", "lammps"))
assert v.attrs["dem.contact"] in (b"vibro", "vibro") and l.attrs["dem.contact"] in (b"lammps", "lammps")
assert v["jitter"][0] != l["jitter"][0] or v["s"][0] != l["s"][0], (v["jitter"][0], l["jitter"][0])
PY
    ;;
  demo_sync)
    # the demo's synchronization movie shows what its caption says (README "What vibro demo
    # makes"): real steel (200 GPa), h = 1.63; at A = 0.14 the dilute cell (300 grains) ends on one
    # period-1 orbit, at A = 0.095 the grains stay aperiodic with s near its random floor
    # sqrt(pi / (4 N)) = 0.051 (random phases give s > 4 x floor with probability ~ exp(-4 pi) = 3e-6)
    expect_status 0 "$vibro" demo --scene dem_sync_vs_async_side -o d --quiet
    [ -s d/dem_sync_vs_async_side.mp4 ] || { echo "FAIL: no movie"; fail=1; }
    /usr/bin/python3 - <<'PY' || fail=1
import h5py
sync, asyn = (h5py.File("d/%s.h5" % n, "r")["results"].attrs for n in ("dem_sync_A014", "dem_async_A0095"))
for r in (sync, asyn):
    assert r["absorbing"] == 1 and r["steps_per_period"] > 40000, dict(r)   # E = 200 GPa: ~45000 steps
assert sync["s"] > 0.99 and sync["c"] > 0.99 and sync["c_period"] == 1, dict(sync)
assert asyn["c"] < 0.05 and asyn["s"] < 4 * asyn["s_floor"], dict(asyn)
PY
    ;;
  dem_skip_observables)
    # Free-flight skipping (dem.skip) against the stepped engine through a run's observables, at
    # the issue's three state points (h = 1.88, A = 0.105, phi = 0.1 / 0.3 / 0.5, 3 seeds each,
    # N = 200, the default steel): T_ss and its error, T at the end, the absorbing verdict and
    # time (phi = 0.1 from v0 = 0.5 reaches the absorbing state at 35-49 periods), the
    # synchronization s and c (dem.phase, 16-period tracker), collision rate and plate fractions
    # are the same, to the last digit: skipping gives the stepped engine's trajectory bit for
    # bit, and its observables read the free grains on their flights without stepping them.
    printf 'engine = "dem";\nrun = { label = "sk"; duration = 20.0; sample_dt = 0.25; transient = -1.0; seed = 7; };\ndem = { N = 200; phi = 0.3; h = 1.88; A = 0.105; v0 = 1.0; phase = true; };\noutput = { hdf5 = "none"; };\n' > sk.cfg
    for sk in true false; do
      expect_status 0 "$vibro" sweep sk.cfg --vary dem.phi=0.3,0.5 --seeds 3 --set dem.skip=$sk -j 1 --quiet --json -o act_$sk.h5
      cp out.txt act_$sk.json
      expect_status 0 "$vibro" sweep sk.cfg --vary dem.phi=0.1 --seeds 3 --set dem.skip=$sk --set run.duration=60 --set dem.v0=0.5 -j 1 --quiet --json -o abs_$sk.h5
      cp out.txt abs_$sk.json
    done
    /usr/bin/python3 - <<'PY' || fail=1
import json
keys = ("T_ss", "T_ss_err", "T_final", "absorbing", "t_absorbing", "s", "c", "coll_rate", "floor_frac", "ceil_frac", "steps")
n_abs = 0
for part in ("act", "abs"):
    on, off = (json.load(open("%s_%s.json" % (part, sk))) for sk in ("true", "false"))
    assert on["n_failed"] == 0 and off["n_failed"] == 0 and on["n_points"] == off["n_points"] == (6 if part == "act" else 3)
    for a, b in zip(on["points"], off["points"]):
        sa, sb = a["summary"], b["summary"]
        assert a["dem.phi"] == b["dem.phi"] and a["seed"] == b["seed"]
        for k in keys:
            assert sa[k] == sb[k], (part, a["dem.phi"], a["seed"], k, sa[k], sb[k])
        assert sa["s"] is not None and sa["c"] is not None, sa
        n_abs += bool(sa["absorbing"])
        if part == "abs":
            assert sa["absorbing"] and 20 < sa["t_absorbing"] < 60, sa
        else:
            assert not sa["absorbing"] and sa["T_ss"] > 0.01, sa
assert n_abs == 3, n_abs
PY
    ;;
  *) echo "unknown case $case_name"; exit 2 ;;
esac
exit $fail
