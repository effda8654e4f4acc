#!/bin/bash
# Fails when a source file includes the same header twice. `#pragma once` makes a repeated
# include compile, so a scripted edit that pasted one after every line (tests/test_offload.cpp,
# 79 copies) went unseen; this check is what notices.
# usage: check_includes.sh [ROOT | FILE...]   (ROOT, default the repository: its kernels/
# runtime/ apps/ tests/ bench/ fuzz/ sources)
set -euo pipefail
if [ $# -eq 1 ] && [ -d "$1" ]; then
  root=$1
  files=()
  for d in kernels runtime apps tests bench fuzz; do
    [ -d "$root/$d" ] || continue
    while IFS= read -r -d '' f; do files+=("$f"); done < <(
      find "$root/$d" -type f \( -name '*.cpp' -o -name '*.hpp' -o -name '*.h' -o -name '*.cc' \
        -o -name '*.inc' \) -print0 | sort -z)
  done
elif [ $# -eq 0 ]; then
  exec "$0" "$(cd "$(dirname "$0")/.." && pwd)"
else
  files=("$@")
fi
[ ${#files[@]} -gt 0 ] || { echo "check_includes.sh: no source files found" >&2; exit 1; }
# One line per repeat: FILE:LINE: HEADER included again (first at line N). A header named in
# both branches of an #if/#else would be reported too; none is, and that is rare enough to
# restructure instead of teaching this check the preprocessor.
awk '
  FNR == 1 { delete first }
  match($0, /^[ \t]*#[ \t]*include[ \t]*[<"][^>"]+[>"]/) {
    h = substr($0, RSTART, RLENGTH); sub(/^[ \t]*#[ \t]*include[ \t]*/, "", h)
    if (h in first) { printf "%s:%d: %s included again (first at line %d)\n", FILENAME, FNR, h, first[h]; bad = 1 }
    else first[h] = FNR
  }
  END { exit bad }
' "${files[@]}"
