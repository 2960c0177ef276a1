#!/usr/bin/env bash
# Regenerate the seed corpora of fuzz_traj and fuzz_checkpoint from files vibro writes: small
# runs of each engine, converted to recipes (h5recipe.h) by h5_to_recipe.py.
# usage: tests/fuzz/make_corpus.sh build/src/cli/vibro
set -euo pipefail
vibro=$(realpath "$1")
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
work=$(mktemp -d /tmp/vibro-corpus-XXXXXX)
trap 'rm -rf "$work"' EXIT
cd "$work"
conv="/usr/bin/python3 $here/h5_to_recipe.py"
cat > tc.cfg <<'CFG'
engine = "cg";
run = { duration = 2.0; sample_dt = 1.0; seed = 2; label = "tc"; };
cg = { N = 12; phi = 0.3; tau_s = 1.0; };
output = { trajectory = true; frame_dt = 1.0; };
CFG
cat > td.cfg <<'CFG'
engine = "dem";
run = { duration = 0.5; sample_dt = 0.25; seed = 3; label = "td"; };
dem = { N = 6; phi = 0.2; E = 1e8; phase = true; };
output = { trajectory = true; frame_dt = 0.25; };
CFG
cat > cc.cfg <<'CFG'
engine = "cg";
run = { duration = 3.0; sample_dt = 1.0; seed = 4; label = "cc"; };
cg = { N = 10; phi = 0.3; tau_s = 2.0; };
output = { checkpoint = true; };
CFG
cat > cd.cfg <<'CFG'
engine = "dem";
run = { duration = 0.5; sample_dt = 0.25; seed = 5; label = "cd"; };
dem = { N = 4; phi = 0.2; E = 1e8; };
output = { checkpoint = true; };
CFG
for s in tc td cc cd; do "$vibro" run $s.cfg --quiet; done
mkdir -p "$here/corpus-traj" "$here/corpus-checkpoint"
# the seeds made here are replaced; regression inputs kept from campaigns (oom-*, crash-*) stay
rm -f "$here"/corpus-traj/t[cd] "$here"/corpus-checkpoint/c[cd]-[01]
for s in tc td; do
  $conv $s.h5 "$here/corpus-traj/$s" --only /scene/text --only /particles --only /observables/z_floor
done
for s in cc cd; do
  for fl in 0 1; do
    $conv $s.h5 "$here/corpus-checkpoint/$s-$fl" --flags $fl --only /scene/text --only /checkpoint
  done
done
ls -l "$here/corpus-traj" "$here/corpus-checkpoint"
