#!/bin/bash
# ctest LammpsCheck.TinyPeriodicPacking: configs/ci/tiny.toml's mixture (400 spheres, PSR 2,
# FC 30 %) prepared in a periodic cell and probed both ways, then tools/lammps_check.py: LAMMPS's
# stress within 1e-6 and its G0 within 1 % of tamp's linear and dynamic G0 (exit 3 otherwise),
# and its refusals of a missing file and of a walls result, one line each.
# usage: tools/lammps_check_ci.sh TAMP [LMP]
set -euo pipefail
TAMP=$1 LMP=${2:-lmp}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
CHECK="$ROOT/tools/lammps_check.py"
D=$(mktemp -d)
trap 'rm -rf "$D"' EXIT
for m in linear dynamic; do
  "$TAMP" run "$ROOT/configs/ci/tiny.toml" --set sample.boundary='"periodic"' \
    --set probe.method="\"$m\"" --threads 1 -o "$D/$m.h5" > /dev/null
done
/usr/bin/python3 "$CHECK" "$D/linear.h5" "$D/dynamic.h5" --lmp "$LMP"

refuses() {  # refuses EXPECTED_LINE ARGS...: exit 1 with exactly that line on stderr
  local want=$1; shift
  set +e; got=$(/usr/bin/python3 "$CHECK" "$@" --lmp "$LMP" 2>&1 >/dev/null); rc=$?; set -e
  if [ "$rc" != 1 ] || [ "$got" != "$want" ]; then
    echo "expected exit 1 and '$want', got exit $rc and '$got'" >&2; exit 1
  fi
}
refuses "lammps_check: $D/none.h5: no such file" "$D/none.h5"
cp "$D/linear.h5" "$D/walls.h5"
/usr/bin/python3 -c 'import h5py, sys; h5py.File(sys.argv[1], "r+")["results"].attrs["boundary"] = "walls"' "$D/walls.h5"
refuses "lammps_check: $D/walls.h5: boundary is 'walls', not 'periodic' (LAMMPS gets the periodic cell only)" "$D/walls.h5"
echo "lammps_check_ci: passed"
