#!/bin/bash
# Compiles a one-line file that includes HEADER with a target's include flags, as a source file
# of that target would: the layering holds when a layer's headers are out of reach of the
# layers below it (kernels/ cannot see runtime/), so "fails" passes only when the compile
# fails because HEADER is not found, and "compiles" (the control) only when it compiles.
# usage: check_layering.sh fails|compiles HEADER COMPILER [FLAG...]
set -uo pipefail
[ $# -ge 3 ] || { echo "usage: check_layering.sh fails|compiles HEADER COMPILER [FLAG...]" >&2; exit 2; }
mode=$1 header=$2
shift 2
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
printf '#include "%s"\n' "$header" > "$dir/probe.cpp"
"$@" -fsyntax-only "$dir/probe.cpp" > "$dir/log" 2>&1
rc=$?
case $mode in
  compiles)
    if [ $rc -eq 0 ]; then echo "ok: \"$header\" compiles"; exit 0; fi
    cat "$dir/log"; echo "FAIL: \"$header\" does not compile with these flags" >&2; exit 1 ;;
  fails)
    if [ $rc -ne 0 ] && grep -q "$header: No such file" "$dir/log"; then
      echo "ok: \"$header\" is out of reach"; exit 0
    fi
    cat "$dir/log"
    echo "FAIL: \"$header\" is reachable with these flags (rc $rc): the layering is not enforced" >&2
    exit 1 ;;
  *) echo "check_layering.sh: mode must be fails or compiles, got '$mode'" >&2; exit 2 ;;
esac
