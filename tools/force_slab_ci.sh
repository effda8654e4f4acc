#!/bin/bash
# ctest ForceSlab.TinySample: tools/force_slab.py on configs/ci/tiny.toml's 400-sphere sample
# (six walls): a PNG for the default slab; a slab holding the whole box draws every sphere and
# every stored contact; bad input is refused with one line and exit 1, bad syntax with exit 2.
# usage: tools/force_slab_ci.sh TAMP
set -euo pipefail
TAMP=$1
ROOT=$(cd "$(dirname "$0")/.." && pwd)
SLAB="$ROOT/tools/force_slab.py"
D=$(mktemp -d)
trap 'rm -rf "$D"' EXIT
"$TAMP" run "$ROOT/configs/ci/tiny.toml" --threads 1 -o "$D/tiny.h5" > /dev/null
die() { echo "force_slab_ci: $*" >&2; exit 1; }

/usr/bin/python3 "$SLAB" "$D/tiny.h5" > /dev/null
[ "$(head -c 8 "$D/tiny_slab_y.png" | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a ] ||
  die "$D/tiny_slab_y.png is not a PNG"

stored=$(/usr/bin/python3 -c 'import h5py, sys; print(len(h5py.File(sys.argv[1])["contacts/i"]))' \
  "$D/tiny.h5")
got=$(/usr/bin/python3 "$SLAB" "$D/tiny.h5" --axis x --thickness 1 --unit m -o "$D/all.png")
[[ "$got" == *", 400 spheres, $stored contacts of $stored" ]] ||
  die "a slab holding the whole box: expected 400 spheres and all $stored contacts, got '$got'"

refuses() {  # refuses STATUS EXPECTED_LINE ARGS...: that exit status and, for 1, that one line
  local status=$1 want=$2; shift 2
  set +e; got=$(/usr/bin/python3 "$SLAB" "$@" -o "$D/bad.png" 2>&1 >/dev/null); rc=$?; set -e
  if [ "$rc" != "$status" ] || { [ "$status" = 1 ] && [ "$got" != "$want" ]; }; then
    die "expected exit $status and '$want', got exit $rc and '$got'"
  fi
  [ ! -e "$D/bad.png" ] || die "a refused run wrote $D/bad.png"
}
refuses 1 "force_slab: $D/none.h5: no such file" "$D/none.h5"
refuses 1 "force_slab: $D/tiny.xdmf: not an HDF5 file" "$D/tiny.xdmf"
/usr/bin/python3 -c 'import h5py, sys; h5py.File(sys.argv[1], "w")["particles/x"] = [0.0]' \
  "$D/other.h5"
refuses 1 "force_slab: $D/other.h5: not a tamp result (no /particles/y)" "$D/other.h5"
refuses 1 "force_slab: $D/tiny.h5: axis 'w' is not x, y or z" "$D/tiny.h5" --axis w
refuses 1 "force_slab: $D/tiny.h5: no sphere centre in the slab y = 1 +- 0.005 m" \
  "$D/tiny.h5" --at 1 --thickness 0.01 --unit m
refuses 2 "" "$D/tiny.h5" --thickness
echo "force_slab_ci: passed"
