#!/bin/bash
# Installs a tamp .deb on a fresh Debian 12 and runs it there, without the source tree: a
# minimal system from debootstrap (--variant=minbase) in a chroot, `apt-get install ./DEB`
# (apt fetches the Depends and Recommends from the Debian archive), then tamp --version,
# tamp run on the installed configs/ci/tiny.toml and configs/default.toml, tamp info,
# tamp-figures --help and tamp-chart --help, and at the end apt-get remove leaves nothing of
# /usr/share/tamp behind. Downloads a base system and tamp's dependencies (1.4 GB on disk),
# so it is not part of CI. Needs root and debootstrap (apt-get install debootstrap).
#   tools/check_deb.sh DEB [MIRROR]     MIRROR default http://deb.debian.org/debian
# The chroot is removed at the end; KEEP=1 keeps it (its path is printed). TAMP_DEFAULT=0 skips
# the configs/default.toml run (8000 spheres, 35 s on one thread).
set -euo pipefail
[ $# -ge 1 ] && [ $# -le 2 ] || { echo "usage: tools/check_deb.sh DEB [MIRROR]" >&2; exit 2; }
DEB=$(realpath "$1") MIRROR=${2:-http://deb.debian.org/debian}
[ -f "$DEB" ] || { echo "check_deb: $1: no such file" >&2; exit 1; }
[ "$(id -u)" = 0 ] || { echo "check_deb: needs root (debootstrap, chroot)" >&2; exit 1; }
command -v debootstrap > /dev/null ||
  { echo "check_deb: no debootstrap (apt-get install debootstrap)" >&2; exit 1; }
ROOT=$(mktemp -d /tmp/tamp-deb-check.XXXXXX)
chmod 755 "$ROOT"  # apt downloads as the user _apt, who must reach /var/lib/apt inside
cleanup() {
  umount "$ROOT/dev/pts" "$ROOT/proc" 2> /dev/null || true
  if [ "${KEEP:-0}" = 1 ]; then echo "check_deb: chroot kept in $ROOT"
  else rm -rf --one-file-system "$ROOT"; fi
}
trap cleanup EXIT
step() { echo "check_deb: $*"; }
in_root() { chroot "$ROOT" /usr/bin/env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/root \
  DEBIAN_FRONTEND=noninteractive "$@"; }

step "debootstrap --variant=minbase bookworm $ROOT $MIRROR"
debootstrap --variant=minbase bookworm "$ROOT" "$MIRROR" > "$ROOT.debootstrap.log" 2>&1 ||
  { echo "check_deb: debootstrap failed, see $ROOT.debootstrap.log" >&2; exit 1; }
rm -f "$ROOT.debootstrap.log"
mount -t proc proc "$ROOT/proc"
mount --bind /dev/pts "$ROOT/dev/pts"  # dpkg's terminal log
step "fresh system: $(du -shx "$ROOT" | cut -f1)"
cp "$DEB" "$ROOT/tmp/"
step "apt-get install /tmp/$(basename "$DEB")"
in_root apt-get update -qq
in_root apt-get install -y -qq "/tmp/$(basename "$DEB")" > "$ROOT/tmp/apt.log" ||
  { tail -20 "$ROOT/tmp/apt.log" >&2; exit 1; }
step "downloaded: $(du -sh "$ROOT/var/cache/apt/archives" | cut -f1) of packages"
in_root apt-get clean
packages=$(in_root dpkg-query -W -f '${db:Status-Abbrev}\n' | grep -c '^ii')
step "installed: $(du -shx "$ROOT" | cut -f1), $packages packages"
step "tamp's Depends: $(in_root dpkg-query -W -f '${Depends}' tamp)"
in_root bash -ec 'cd /tmp; TIMEFORMAT="%R s wall"
  tamp --version
  time tamp run /usr/share/tamp/configs/ci/tiny.toml -o tiny.h5 --threads 1 > tiny.json
  tamp info tiny.h5 | grep -E "^(G0|Np|void_ratio) ="
  tamp-figures --help | head -1
  tamp-chart --help | head -1' 2>&1 | sed 's/^/  /'
if [ "${TAMP_DEFAULT:-1}" = 1 ]; then
  in_root bash -ec 'cd /tmp; TIMEFORMAT="%R s wall"
    time tamp run /usr/share/tamp/configs/default.toml -o default.h5 --threads 1 > default.json
    tamp info default.h5 | grep -E "^(G0|Np|void_ratio) ="' 2>&1 | sed 's/^/  /'
fi
step "apt-get remove tamp"
in_root apt-get remove -y -qq tamp > /dev/null
if [ -e "$ROOT/usr/share/tamp" ]; then
  echo "check_deb: left after removal:" >&2; find "$ROOT/usr/share/tamp" >&2; exit 1
fi
step "passed"
