#!/bin/sh
# DEM observables of the accuracy study against the time step dt = t_c/n and Young's modulus E
# (driven by tools/accuracy/run.sh; one `vibro sweep` per group of settings, each point single
# threaded so the wall times compare run costs; JSON summaries written to OUT/dem_obs_*.json).
#
#   tools/accuracy/dem_obs.sh reduced|full OUT
#
# Observables (the paper's steel beads, restitution 0.9, friction 0.3):
#   tss    T_ss at an active point: h = 1.88, A = 0.105, phi = 0.5
#   ssync  s and c at a synchronized point (isolated-grain map, media/fig2c.png): h = 1.2, A = 0.025, phi = 0.05
#   sasync s and c at an asynchronized point: h = 1.88, A = 0.105, phi = 0.05
#   phic   absorbing or active near phi_c: h = 1.88, A = 0.105, phi = 0.15 (cold start v0 = 1 decays
#          towards T_absorb at phi = 0.1 within 40 periods and stays active at phi = 0.2)
set -eu
SIZE=$1
OUT=$2
VIBRO=${VIBRO:-build/src/cli/vibro}
JOBS=${JOBS:-2}
mkdir -p "$OUT"

if [ "$SIZE" = full ]; then
  N_T=1000; D_T=30; N_S=200; D_S=40; N_C=1000; D_C=60; SEEDS_C=2
  STIFF_N="10,15,20,30,60,120"; SOFT_E="2e10,2e9"; SOFTER_E="2e8,2e7"; SOFT_N="10,30,120"
else
  N_T=500; D_T=20; N_S=100; D_S=32; N_C=500; D_C=40; SEEDS_C=1
  STIFF_N="10,20,30,60"; SOFT_E="2e9"; SOFTER_E="2e7"; SOFT_N="10,30"
fi

scene="$OUT/dem_obs.cfg"
cat > "$scene" <<CFG
engine = "dem";
run = { label = "acc_dem"; duration = 20.0; sample_dt = 0.25; transient = -1.0; seed = 7; };
dem = { N = 500; phi = 0.5; h = 1.88; A = 0.105; v0 = 1.0; phase = false; };
output = { hdf5 = "none"; };
CFG

# obs name, then the --set arguments of that observable
sweep_obs() {
  name=$1; shift
  for grp in stiff soft softer; do
    case $grp in
      stiff)  vary_E="2e11"; vary_n=$STIFF_N; extra="" ;;
      soft)   vary_E=$SOFT_E; vary_n=$SOFT_N; extra="" ;;
      softer) vary_E=$SOFTER_E; vary_n=$SOFT_N; extra="--set dem.max_overlap=0.2" ;;
    esac
    # shellcheck disable=SC2086
    "$VIBRO" sweep "$scene" --vary dem.E=$vary_E --vary dem.dt_per_tc=$vary_n "$@" $extra \
      --set run.threads=1 -j "$JOBS" --force --quiet --json -o "$OUT/dem_obs_${name}_$grp.h5" \
      > "$OUT/dem_obs_${name}_$grp.json"
  done
}

sweep_obs tss --set dem.N=$N_T --set dem.phi=0.5 --set run.duration=$D_T
sweep_obs ssync --set dem.N=$N_S --set dem.phi=0.05 --set dem.h=1.2 --set dem.A=0.025 --set dem.phase=true \
  --set run.duration=$D_S
sweep_obs sasync --set dem.N=$N_S --set dem.phi=0.05 --set dem.phase=true --set run.duration=$D_S
sweep_obs phic --set dem.N=$N_C --set dem.phi=0.15 --set run.duration=$D_C --seeds $SEEDS_C
