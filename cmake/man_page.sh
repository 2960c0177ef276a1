#!/usr/bin/env bash
# man_page.sh HELP2MAN VIBRO OUT: the man page vibro.1 from the help texts of the built binary:
# help2man turns `vibro --help` / `--version` into NAME, SYNOPSIS and DESCRIPTION, and the
# include file below adds every command's --help and the help topics, verbatim (roff-escaped).
set -euo pipefail
help2man=$1 vibro=$2 out=$3
inc=$(mktemp)
trap 'rm -f "$inc"' EXIT
verbatim() { # roff-escape stdin into a no-fill block
  echo ".nf"
  sed -e 's/\\/\\e/g' -e "s/^\\([.']\\)/\\\\\\&\\1/"
  echo ".fi"
}
{
  echo "[COMMANDS]"
  for c in run theory sweep transition syncmap render export demo help; do
    "$vibro" "$c" --help >/dev/null 2>&1 || continue
    echo ".SS \"vibro $c\""
    "$vibro" "$c" --help | verbatim
  done
  for t in scene json output units; do
    echo "[$(echo "$t" | tr a-z A-Z | sed -e 's/^SCENE$/SCENE KEYS/' -e 's/^JSON$/JSON SUMMARY/' \
            -e 's/^OUTPUT$/FILES/' -e 's/^UNITS$/UNITS/')]"
    "$vibro" help "$t" | verbatim
  done
  echo "[EXIT STATUS]"
  "$vibro" help exit | verbatim
  echo "[SEE ALSO]"
  echo "h5dump(1), ffprobe(1); the Python module: python3 -c 'import vibro; help(vibro)'"
} >"$inc"
"$help2man" --no-info --section=1 --name="simulator and headless renderer of vibrated quasi-2D granular layers" \
  --version-string="$("$vibro" --version | head -n 1)" --include="$inc" --output="$out.tmp" "$vibro"
mv "$out.tmp" "$out"
