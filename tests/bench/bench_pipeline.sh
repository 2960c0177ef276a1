#!/usr/bin/env bash
# Benchmark of the movie pipeline (engine -> render thread -> encoder thread): wall time of a
# full movie run against each stage alone, measured side by side in one run.
#   engine   the run without images (frames still taken: trajectory to HDF5)
#   draw     render + encode alone: `vibro render` of that trajectory
#   movie    the full run with the MP4 (engine, renderer and encoder in their own threads)
# A pipeline costs about max(engine, draw), a serial loop engine + draw.
# usage: tests/bench/bench_pipeline.sh [VIBRO] [OUT.csv]
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
vibro=${1:-$here/build/src/cli/vibro}
out=${2:-$here/tests/bench/results/pipeline_$(date +%F).csv}
work=$(mktemp -d /tmp/vibro-pipe-XXXXXX)
trap 'rm -rf "$work"' EXIT
cat > "$work/pipe.cfg" <<'CFG'
engine = "dem";
run = { duration = 10.0; sample_dt = 0.25; seed = 3; label = "pipe"; };
dem = { N = 2000; phi = 0.4; h = 1.88; A = 0.105; E = 2e10; phase = false; };
output = { frame_dt = 0.05; fps = 30.0; crf = 23; preset = "veryfast"; };
render = { view = "top"; colour = "energy"; width = 1280; height = 720; };
CFG
wall() { local t0 t1; t0=$(date +%s.%N); "$@" > /dev/null 2>&1; t1=$(date +%s.%N); awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }'; }
echo "case,wall_s,frames,load_avg" > "$out.tmp"
for rep in 1 2 3; do
  rm -f "$work"/*.h5 "$work"/*.mp4
  te=$(wall "$vibro" run "$work/pipe.cfg" -o "$work" --quiet --force --set output.trajectory=true --set output.hdf5=traj.h5)
  td=$(wall "$vibro" render "$work/traj.h5" -o "$work" --quiet --force --set output.mp4=draw.mp4)
  tm=$(wall "$vibro" run "$work/pipe.cfg" -o "$work" --quiet --force --set output.mp4=movie.mp4 --set output.hdf5=movie.h5)
  frames=$(ffprobe -v error -count_frames -select_streams v:0 -show_entries stream=nb_read_frames -of csv=p=0 "$work/movie.mp4")
  load=$(cut -d' ' -f1 /proc/loadavg)
  printf 'engine,%.3f,%s,%s\ndraw,%.3f,%s,%s\nmovie,%.3f,%s,%s\n' "$te" "$frames" "$load" "$td" "$frames" "$load" "$tm" "$frames" "$load" >> "$out.tmp"
  awk -v r="$rep" -v e="$te" -v d="$td" -v m="$tm" -v l="$load" 'BEGIN {
    mx = e > d ? e : d
    printf "rep %d: engine %.2f s, draw %.2f s, movie %.2f s; movie / max(stages) = %.2f, movie / sum = %.2f (load %s)\n", r, e, d, m, m / mx, m / (e + d), l }'
done
mv "$out.tmp" "$out"
echo "wrote $out"
