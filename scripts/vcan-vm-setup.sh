#!/bin/sh
# vcan-vm-setup.sh: what `make test-vcan` needs to boot a small VM with a real
# vcan0 (see scripts/vcan-vm-run.sh). Idempotent and quick when all is there:
#   Debian: qemu-system-x86 (no recommends), linux-image-amd64 (a kernel with
#           vcan as a module), busybox-static (virtme-ng's initramfs)
#   PyPI:   virtme-ng, pinned, into the project's .venv
# Prints the kernel image to boot (/boot/vmlinuz-VERSION) on its last line.
set -eu
BIN=${BIN:-.venv/bin}
VIRTME_NG_VERSION=1.42
die() { echo "vcan-vm-setup: $*" >&2; exit 1; }

# The newest kernel in /boot that has the vcan module, if any.
vcan_kernel() {
    for k in $(ls /boot/vmlinuz-* 2>/dev/null | sort -V); do
        v=${k#/boot/vmlinuz-}
        [ -n "$(find "/lib/modules/$v" -name 'vcan.ko*' 2>/dev/null | head -n 1)" ] && echo "$k"
    done | tail -n 1
}
installed() { dpkg-query -W -f '${Status}' "$1" 2>/dev/null | grep -q 'ok installed'; }

missing=
command -v qemu-system-x86_64 >/dev/null 2>&1 || missing="$missing qemu-system-x86"
[ -n "$(vcan_kernel)" ] || missing="$missing linux-image-amd64"
installed busybox-static || missing="$missing busybox-static"   # virtme-ng's initramfs
if [ -n "$missing" ]; then
    [ "$(id -u)" = 0 ] || die "missing Debian packages:$missing (run as root, or: sudo apt-get install --no-install-recommends$missing)"
    command -v apt-get >/dev/null 2>&1 || die "missing:$missing, and no apt-get to install them"
    echo "vcan-vm-setup: installing$missing" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >&2
    # shellcheck disable=SC2086
    apt-get install -y -qq --no-install-recommends $missing >&2
fi

[ -x "$BIN/python" ] || die "$BIN/python missing: run make first"
if [ "$("$BIN/python" -c 'import importlib.metadata as m; print(m.version("virtme-ng"))' 2>/dev/null)" != "$VIRTME_NG_VERSION" ]; then
    echo "vcan-vm-setup: installing virtme-ng==$VIRTME_NG_VERSION into $BIN" >&2
    "$BIN/python" -m pip install -q --disable-pip-version-check "virtme-ng==$VIRTME_NG_VERSION" >&2
fi
[ -x "$BIN/vng" ] || die "$BIN/vng missing after installing virtme-ng"

kernel=$(vcan_kernel)
[ -n "$kernel" ] || die "no kernel in /boot with a vcan module (install linux-image-amd64)"
echo "$kernel"
