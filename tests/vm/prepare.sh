#!/bin/sh
# Prepare the SocketCAN smoke-test VM (tests/vm/socketcan_vm.py) under $1 (out/vm),
# idempotently: qemu-system-x86 from apt (as root), the current Debian kernel package and
# busybox-static downloaded (not installed) and unpacked, an initramfs, a one-off KVM probe.
# Without apt-get or root it says what is missing and exits 0 (tests/vm then skip).
set -eu
VM_DIR=$1
HERE=${0%/*}
export DEBIAN_FRONTEND=noninteractive

if ! command -v apt-get >/dev/null 2>&1 || ! command -v apt-cache >/dev/null 2>&1; then
    echo "socketcan-vm: no apt-get/apt-cache here: cannot fetch qemu and a Debian kernel; tests/vm skip"
    exit 0
fi
if ! command -v qemu-system-x86_64 >/dev/null 2>&1; then
    if [ "$(id -u)" != 0 ]; then
        echo "socketcan-vm: qemu-system-x86_64 missing and not root (apt-get install qemu-system-x86 needs root); tests/vm skip"
        exit 0
    fi
    apt-get install -y -q qemu-system-x86 >/dev/null \
        || { apt-get update -q && apt-get install -y -q qemu-system-x86 >/dev/null; } \
        || { echo "socketcan-vm: apt-get could not install qemu-system-x86; tests/vm skip"; exit 0; }
fi

KPKG=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/ {print $2; exit}')
if [ -z "$KPKG" ]; then
    echo "socketcan-vm: apt-cache knows no linux-image-amd64 (apt-get update?); tests/vm skip"
    exit 0
fi
KVER=${KPKG#linux-image-}
mkdir -p "$VM_DIR/debs"
if [ ! -f "$VM_DIR/root/boot/vmlinuz-$KVER" ] || [ ! -x "$VM_DIR/root/bin/busybox" ]; then
    rm -rf "$VM_DIR/root" "$VM_DIR/debs"/*.deb
    ( cd "$VM_DIR/debs" && apt-get download -q -o APT::Sandbox::User=root "$KPKG" busybox-static ) \
        || { echo "socketcan-vm: apt-get download $KPKG busybox-static failed; tests/vm skip"; exit 0; }
    for deb in "$VM_DIR"/debs/*.deb; do dpkg-deb -x "$deb" "$VM_DIR/root"; done
fi
if [ "$(cat "$VM_DIR/kernel-version" 2>/dev/null)" != "$KVER" ]; then
    rm -f "$VM_DIR/initramfs.gz" "$VM_DIR/kvm-probe"
fi
if [ ! -f "$VM_DIR/initramfs.gz" ] || [ "$HERE/init.sh" -nt "$VM_DIR/initramfs.gz" ] \
        || [ "$HERE/initramfs.py" -nt "$VM_DIR/initramfs.gz" ]; then
    python3 "$HERE/initramfs.py" "$VM_DIR/root" "$KVER" "$VM_DIR/initramfs.gz"
    cp "$VM_DIR/root/boot/vmlinuz-$KVER" "$VM_DIR/vmlinuz"
    echo "$KVER" > "$VM_DIR/kernel-version"
fi
if [ ! -f "$VM_DIR/kvm-probe" ]; then
    python3 "$HERE/socketcan_vm.py" --vm-dir "$VM_DIR" --probe-kvm
fi
echo "socketcan-vm: kernel $KVER, $(python3 "$HERE/socketcan_vm.py" --vm-dir "$VM_DIR" --status)"
