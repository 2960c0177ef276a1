#!/bin/sh
# Regenerate the movies and stills under media/ from `vibro demo` (draft quality): every movie
# of the demo and its still, copied from the demo's output directory. The figures have their
# own commands (tools/fig3.sh, tools/fig2ab.sh, tools/fig2c.sh, tools/accuracy/run.sh).
#
# Environment: VIBRO (default build/src/cli/vibro), WORK (default build/media-demo).
set -eu
cd "$(dirname "$0")/.."
VIBRO=${VIBRO:-build/src/cli/vibro}
WORK=${WORK:-build/media-demo}
[ -x "$VIBRO" ] || { echo "make_media.sh: $VIBRO not found; build first (./setup.sh build)" >&2; exit 2; }
"$VIBRO" demo -o "$WORK" --force
mkdir -p media
for f in "$WORK"/*.mp4; do
  size=$(stat -c %s "$f")
  if [ "$size" -gt 5000000 ]; then
    echo "make_media.sh: $f is $size bytes, over the 5 MB budget of media/" >&2
    exit 1
  fi
  cp "$f" media/
  still="${f%.mp4}.png"
  [ -f "$still" ] && cp "$still" media/
done
ls -l media/
