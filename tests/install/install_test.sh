#!/usr/bin/env bash
# install_test.sh BUILD PYTHON CC: install BUILD into a temporary prefix and use everything from
# there, in a directory outside the source and build trees.
set -euo pipefail
build=$1 python=$2 cc=$3
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
P=$tmp/prefix
fail() { echo "install test: $*" >&2; exit 1; }

cmake --install "$build" --prefix "$P" >"$tmp/install.log" || { cat "$tmp/install.log"; fail "cmake --install failed"; }
for f in bin/vibro share/man/man1/vibro.1 share/bash-completion/completions/vibro share/vibro/fonts/DejaVuSans.ttf \
         include/vibro/api.h include/vibro/cg.h include/vibro/render.h; do
  [ -e "$P/$f" ] || fail "$f not installed"
done
lib=$(ls "$P"/lib*/libvibro.so 2>/dev/null | head -n 1) || true
[ -n "$lib" ] || fail "libvibro.so not installed"
libdir=$(dirname "$lib")
[ -f "$libdir/pkgconfig/vibro.pc" ] || fail "vibro.pc not installed"

# The prefix is moved before use: every path the installed files use must be relative.
mv "$P" "$tmp/moved"
P=$tmp/moved
libdir=$P/${libdir#"$tmp/prefix/"}
mkdir "$tmp/work"
cd "$tmp/work"
export PATH="$P/bin:$PATH"

# 1. the installed binary renders a PNG (shaders embedded; font from the prefix)
cat >s.cfg <<'CFG'
engine = "cg";
run = { label = "inst"; duration = 10.0; seed = 3; };
cg = { N = 300; phi = 0.3; };
output = { hdf5 = "none"; frame_dt = 5.0; still = "inst.png"; still_t = 5.0; };
render = { width = 256; height = 144; };
CFG
[ "$(command -v vibro)" = "$P/bin/vibro" ] || fail "PATH does not give the installed vibro"
vibro run s.cfg --quiet >/dev/null || fail "installed vibro run failed"
"$python" - <<'PY' || fail "installed vibro wrote no valid 256 x 144 PNG"
import struct
b = open("inst.png", "rb").read()
assert b[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
w, h = struct.unpack(">II", b[16:24])
assert (w, h) == (256, 144), (w, h)
PY
if command -v strace >/dev/null; then # the font opened is the prefix's copy
  strace -f -e trace=openat -o trace.txt vibro run s.cfg --quiet --force >/dev/null 2>&1
  grep -q "$P/bin/../share/vibro/fonts/DejaVuSans.ttf" trace.txt || fail "the installed vibro did not open the prefix's font"
fi
VIBRO_FONT=/nonexistent/font.ttf vibro run s.cfg --quiet --force >/dev/null 2>err.txt && fail "a missing font was not reported"
grep -q "/nonexistent/font.ttf" err.txt || fail "the font error does not name the file"

# 2. the man page: formats, has the commands, the scene keys and the exit status
man -l "$P/share/man/man1/vibro.1" >man.txt 2>man.err || { cat man.err; fail "man -l failed"; }
for s in "vibro run" "vibro render" "SCENE KEYS" "cg.phi" "EXIT STATUS" "JSON SUMMARY"; do
  grep -q "$s" man.txt || fail "man page lacks '$s'"
done
[ -s man.err ] && { cat man.err; fail "man reported formatting problems"; }

# 3. pkg-config + a C program against libvibro: the theory's closed form and a cg cell
export PKG_CONFIG_PATH=$libdir/pkgconfig
flags=$(pkg-config --cflags --libs vibro) || fail "pkg-config --cflags --libs vibro failed"
case "$flags" in *"-lvibro"*) ;; *) fail "pkg-config gives no -lvibro: $flags" ;; esac
cat >t.c <<'C'
#include <math.h>
#include <stdio.h>
#include <vibro/api.h>
#include <vibro/cg.h>
#include <vibro/theory.h>
int main(void) {
    vb_theory_params p = vb_theory_params_default();
    vb_err err;
    vb_cg_params cp = vb_cg_params_default();
    cp.N = 200;
    vb_cg *w = vb_cg_create(&cp, &err);
    if (!w) return 1;
    int rc = vb_cg_run_until(w, 5.0, &err);
    printf("%s %.12g %ld %d\n", vb_api_version(), vb_theory_T_inf(&p, 0.3), vb_cg_n(w), rc);
    vb_cg_destroy(w);
    return 0;
}
C
# shellcheck disable=SC2086
"$cc" -std=c11 -o t t.c $flags -Wl,-rpath,"$(pkg-config --variable=libdir vibro)" || fail "compiling against libvibro failed"
out=$(./t) || fail "the program linked against libvibro failed"
[ "$out" = "0.1.0 0.0803571608069 200 0" ] || fail "libvibro program printed '$out'"

# 4. the Python module from the prefix (no VIBRO_LIBRARY: it finds the installed library)
pydir=$(ls -d "$P"/lib/python3*/dist-packages | head -n 1)
env -u VIBRO_LIBRARY PYTHONPATH="$pydir" "$python" - "$P" <<'PY' || fail "the installed Python module failed"
import sys
import vibro
assert vibro.__file__.startswith(sys.argv[1]), vibro.__file__
assert vibro.library_path().startswith(sys.argv[1]), vibro.library_path()
c = vibro.Cell("cg", N=200, phi=0.3, seed=2)
t, T = c.run(5.0, sample_dt=1.0)
assert len(T) == 6 and t[-1] == 5.0 and c.t == 5.0
img = c.render(width=128, height=72)
assert img.shape == (72, 128, 3)
assert abs(vibro.theory.T_inf(0.3) - 0.0803571608069) < 1e-12
PY

# 5. bash completion: subcommands, options, scene keys
out=$(bash -c '
  source "$1/share/bash-completion/completions/vibro"
  COMP_WORDS=(vibro ru); COMP_CWORD=1; _vibro; echo "cmd: ${COMPREPLY[*]}"
  COMP_WORDS=(vibro run --pr); COMP_CWORD=2; _vibro; echo "opt: ${COMPREPLY[*]}"
  COMP_WORDS=(vibro run s.cfg --set cg.ph); COMP_CWORD=4; _vibro; echo "key: ${COMPREPLY[*]}"
  COMP_WORDS=(vibro help sc); COMP_CWORD=2; _vibro; echo "topic: ${COMPREPLY[*]}"
' _ "$P" 2>&1)
for want in "cmd: run" "opt: --print-scene" "key: cg.phi=" "topic: scene"; do
  grep -qx -- "$want" <<<"$out" || { echo "$out"; fail "completion: expected '$want'"; }
done
echo "install test: ok ($P)"
