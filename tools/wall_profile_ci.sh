#!/bin/bash
# ctest WallProfile.LatticeAndTinySample: tools/wall_profile.py on a simple cubic lattice of
# touching spheres, whose slab solid fractions are closed forms (slabs of r/2 from a wall:
# 5 pi/48, 11 pi/48, 11 pi/48, 5 pi/48; the core pi/6) and whose probe strains the core by
# half the boundary's strain, and on configs/ci/tiny.toml's 400-sphere sample between walls;
# bad input is refused with one line and exit 1.
# usage: tools/wall_profile_ci.sh TAMP
set -euo pipefail
TAMP=$1
ROOT=$(cd "$(dirname "$0")/.." && pwd)
PROFILE="$ROOT/tools/wall_profile.py"
D=$(mktemp -d)
trap 'rm -rf "$D"' EXIT
die() { echo "wall_profile_ci: $*" >&2; exit 1; }

# 8 x 8 x 8 spheres of radius 1 mm at (2k + 1) mm in a 16 mm box; those of even x index are
# fines, so every slab holds as much fines as coarse; a second file says it is a periodic cell.
/usr/bin/python3 - "$D" <<'EOF'
import sys
import h5py
import numpy as np
r, n = 1e-3, 8
k = np.arange(n)
ix, iy, iz = [a.ravel() for a in np.meshgrid(k, k, k, indexing="ij")]
for name, boundary in (("sc.h5", "walls"), ("sc_cell.h5", "periodic")):
    with h5py.File(f"{sys.argv[1]}/{name}", "w") as f:
        for a, i in zip("xyz", (ix, iy, iz)):
            f[f"prepared/{a}"] = (2 * i + 1) * r
        f["prepared"].attrs["box_lo"] = np.zeros(3)
        f["prepared"].attrs["box_length"] = np.full(3, 2 * n * r)
        f["particles/radius"] = np.full(n ** 3, r)
        f["particles/fraction"] = (ix % 2 == 0).astype(np.int32)
        f.create_group("results").attrs["boundary"] = boundary
# The same lattice after a probe: the box strained by (-1, -1, 9) x 1e-6 (compression
# positive), the spheres moved affinely by half of it, each with two contacts.
eps = np.array([-1e-6, -1e-6, 9e-6])
pos = np.stack([(2 * i + 1) * r for i in (ix, iy, iz)], axis=1)
with h5py.File(f"{sys.argv[1]}/sc_probe.h5", "w") as f:
    for k, a in enumerate("xyz"):
        f[f"prepared/{a}"] = pos[:, k]
        f[f"particles/{a}"] = pos[:, k] - 0.5 * eps[k] * (pos[:, k] - n * r)
    f["prepared"].attrs["box_lo"] = np.zeros(3)
    f["prepared"].attrs["box_length"] = np.full(3, 2 * n * r)
    f["particles"].attrs["box_lo"] = np.zeros(3)
    f["particles"].attrs["box_length"] = 2 * n * r * (1 - eps)
    f["particles"].attrs["state"] = "probe_end"
    f["particles/radius"] = np.full(n ** 3, r)
    f["particles/fraction"] = (ix % 2 == 0).astype(np.int32)
    m = np.arange(n ** 3)
    f["contacts/i"] = np.concatenate([m, m]).astype(np.int32)
    f["contacts/j"] = np.concatenate([(m + 1) % n ** 3, (m + 2) % n ** 3]).astype(np.int32)
    g = f.create_group("results")
    g.attrs["boundary"] = "walls"
    g.attrs["G0"] = 1e8
EOF
got=$(/usr/bin/python3 "$PROFILE" "$D/sc.h5" --unit m --bin 0.0005 --depth 0.002 --csv "$D/sc.csv")
/usr/bin/python3 - "$D/sc.csv" "$got" <<'EOF' || die "lattice profile"
import csv, math, sys
rows = list(csv.DictReader(open(sys.argv[1])))
want = [5 * math.pi / 48, 11 * math.pi / 48, 11 * math.pi / 48, 5 * math.pi / 48]
assert len(rows) == 4, rows
for row, w in zip(rows, want):
    for col, share in (("solid_fraction", 1.0), ("solid_fraction_fines", 0.5),
                       ("solid_fraction_coarse", 0.5)):
        got = float(row[col])
        assert abs(got - share * w) < 1e-12, (row, col, got, share * w)
line = sys.argv[2]
core = f"core: {math.pi / 6:.4f} ({math.pi / 12:.4f}, {math.pi / 12:.4f}, 0.500)"
assert line.endswith(core), (line, core)
EOF

# Half the boundary's strain in the core: ratios 0.5, and G0 over the core's strain twice G0.
got=$(/usr/bin/python3 "$PROFILE" "$D/sc_probe.h5" --unit m --bin 0.0005 --depth 0.002)
[[ "$got" == *"; probe: core strain / boundary's, axial 0.500, lateral 0.500 (216 spheres); G0 over the core's shear strain 200.00 MPa (over the boundary's 100.00)" ]] ||
  die "lattice probe: '$got'"

"$TAMP" run "$ROOT/configs/ci/tiny.toml" --threads 1 -o "$D/tiny.h5" > /dev/null
got=$(/usr/bin/python3 "$PROFILE" "$D/tiny.h5" --depth 1 --png "$D/tiny.png")
[[ "$got" == "$D/tiny.h5: first 0.25 d50: solid "*"; probe: core strain / boundary's, axial "* ]] ||
  die "tiny sample: '$got'"
[ "$(head -c 8 "$D/tiny.png" | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a ] ||
  die "$D/tiny.png is not a PNG"

refuses() {  # refuses EXPECTED_LINE ARGS...: exit 1 and that one line on stderr, no CSV
  local want=$1; shift
  set +e; got=$(/usr/bin/python3 "$PROFILE" "$@" --csv "$D/bad.csv" 2>&1 >/dev/null); rc=$?; set -e
  [ "$rc" = 1 ] && [ "$got" = "$want" ] || die "expected exit 1 and '$want', got exit $rc and '$got'"
  [ ! -e "$D/bad.csv" ] || die "a refused run wrote $D/bad.csv"
}
refuses "wall_profile: $D/none.h5: no such file" "$D/none.h5"
refuses "wall_profile: $D/tiny.xdmf: not an HDF5 file" "$D/tiny.xdmf"
refuses "wall_profile: $D/sc_cell.h5: a periodic cell has no walls" "$D/sc_cell.h5"
refuses "wall_profile: $D/sc.h5: no core left 0.01 m from the walls (box 0.016 m)" \
  "$D/sc.h5" --unit m --depth 0.01 --bin 0.001
refuses "wall_profile: --bin 0 and --depth 3: need 0 < bin <= depth" "$D/sc.h5" --bin 0
set +e; /usr/bin/python3 "$PROFILE" "$D/sc.h5" --unit m --bin 0.0005 --depth 0.002 \
  --csv "$D/no/such/dir.csv" > /dev/null 2> "$D/err"; rc=$?; set -e
[ "$rc" = 1 ] && [ "$(wc -l < "$D/err")" = 1 ] && grep -q "dir.csv: cannot write" "$D/err" ||
  die "an unwritable --csv: exit $rc, '$(cat "$D/err")'"
echo "wall_profile_ci: passed"
