#!/bin/bash
# ctest Install.RunsOutsideTheSourceTree: `cmake --install BUILD --prefix TMP/usr`, then, from
# a directory outside the source tree, the installed tamp prints its version and runs the
# installed configs/ci/tiny.toml (its result lands in that directory), tamp-export-packing reads
# the result, every installed tool answers --help, the tools find the installed configs and tamp,
# and no installed text file names the source or build tree. Fails at the first check that does not
# hold, naming it.
# usage: tools/check_install.sh CMAKE BUILD
set -euo pipefail
CMAKE=$1
BUILD=$(cd "$2" && pwd)
SRC=$(cd "$(dirname "$0")/.." && pwd)
D=$(cd "$(mktemp -d)" && pwd -P)  # the tools resolve their own path: compare like with like
trap 'rm -rf "$D"' EXIT
fail() { echo "check_install: $*" >&2; exit 1; }

"$CMAKE" --install "$BUILD" --prefix "$D/usr" > /dev/null
BIN=$D/usr/bin SHARE=$D/usr/share/tamp
for f in "$BIN/tamp" "$SHARE/configs/default.toml" "$SHARE/configs/ci/tiny.toml" \
         "$D/usr/share/doc/tamp/manual.md" "$D/usr/share/doc/tamp/README.md"; do
  [ -f "$f" ] || fail "${f#"$D"}: not installed"
done
# Text files only: a build with debug information names its sources without reading them.
if grep -rlIF -e "$SRC" -e "$BUILD" "$D/usr"; then fail "the files above name $SRC or $BUILD"; fi

mkdir "$D/work" && cd "$D/work"
"$BIN/tamp" --version | grep -q '^tamp [0-9]' || fail "tamp --version: no version line"
"$BIN/tamp" run "$SHARE/configs/ci/tiny.toml" --threads 1 > run.json
grep -q '"G0":' run.json || fail "tamp run: no G0 in its JSON line"
[ -f tiny.h5 ] || fail "tamp run without -o: no tiny.h5 in the current directory"
"$BIN/tamp" info tiny.h5 | grep -q '^G0 = ' || fail "tamp info tiny.h5: no G0"
"$BIN/tamp-export-packing" tiny.h5 pack.txt > /dev/null
[ "$(head -c 4 pack.txt)" = "400 " ] || fail "tamp-export-packing: pack.txt does not start '400 '"

tools=0
for cmd in "$BIN"/tamp-*; do
  "$cmd" --help > /dev/null || fail "$(basename "$cmd") --help failed"
  tools=$((tools + 1))
done
[ "$tools" -ge 6 ] || fail "only $tools tamp-* commands installed in $BIN"
# The tools' own view of where they are: as the installed command tamp-chart would see it.
paths=$(/usr/bin/python3 -c 'import sys; sys.argv[0] = sys.argv[1]; sys.path.insert(0, sys.argv[2])
import tamp_paths; print(tamp_paths.CONFIGS, tamp_paths.default_tamp())' \
  "$BIN/tamp-chart" "$SHARE/tools")
want="$SHARE/configs $BIN/tamp"
[ "$paths" = "$want" ] || fail "tamp_paths: '$paths', not '$want'"
echo "check_install: passed"
