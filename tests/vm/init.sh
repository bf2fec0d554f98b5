#!/bin/sh
# /init (PID 1, busybox sh) of the SocketCAN smoke-test VM, built into the initramfs by
# tests/vm/initramfs.py. Loads the modules, mounts the host's root read-only at /host
# (virtfs tag hostroot) and the run's output directory (tag vmout) at /out, creates vcan0,
# runs /out/job.sh chrooted into /host with /dev, /proc, /sys and a tmpfs /tmp under it (the
# host's /tmp entries named in /out/tmp_binds bound into it),
# leaves the job's output in /out/output and its exit status in /out/rc, and powers off.
# Console lines starting HILVM- are read by tests/vm/socketcan_vm.py.
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev

fail() {
    echo "HILVM-FAIL $*"
    echo "$*" > /out/error 2>/dev/null
    sync
    poweroff -f
}

while read -r m; do
    insmod "/lib/modules/$m" || fail "insmod $m"
done < /lib/modules/load-order

opts=trans=virtio,version=9p2000.L,msize=262144
mount -t 9p -o "$opts" vmout /out || fail "mount of the output share vmout"
mount -t 9p -o "$opts,ro,cache=loose" hostroot /host || fail "mount of the host root hostroot"

mount -t proc proc /host/proc || fail "mount /host/proc"
mount -t sysfs sysfs /host/sys || fail "mount /host/sys"
mount -t devtmpfs devtmpfs /host/dev || fail "mount /host/dev"
mkdir -p /host/dev/pts /host/dev/shm
mount -t devpts devpts /host/dev/pts
mount -t tmpfs tmpfs /host/dev/shm
# a writable tmpfs /tmp, through which the host's /tmp entries the job needs (its checkout,
# when that lives under /tmp: /out/tmp_binds, one name a line) are bound back, read-only
mkdir -p /hosttmp && mount -o bind /host/tmp /hosttmp || fail "bind of the host's /tmp"
mount -t tmpfs tmpfs /host/tmp || fail "tmpfs on /host/tmp"
if [ -f /out/tmp_binds ]; then
    while read -r name; do
        [ -n "$name" ] || continue
        mkdir -p "/host/tmp/$name" && mount -o bind "/hosttmp/$name" "/host/tmp/$name" \
            || fail "bind of the host's /tmp/$name"
    done < /out/tmp_binds
fi
[ -d /host/run ] && mount -t tmpfs tmpfs /host/run
mkdir /host/tmp/hilvm && mount -o bind /out /host/tmp/hilvm || fail "bind of /out"

ip link set lo up
if ! ip link add dev vcan0 type vcan 2>/dev/null; then
    for hostip in /usr/sbin/ip /sbin/ip /usr/bin/ip /bin/ip; do
        [ -x "/host$hostip" ] && chroot /host "$hostip" link add dev vcan0 type vcan && break
    done
fi
ip link set up vcan0 || fail "no vcan0 (ip link add dev vcan0 type vcan failed)"

echo "HILVM-READY $(cut -d' ' -f1 /proc/uptime)"
chroot /host /bin/sh /tmp/hilvm/job.sh > /out/output 2>&1 < /dev/null
echo $? > /out/rc.tmp && mv /out/rc.tmp /out/rc
echo "HILVM-DONE $(cut -d' ' -f1 /proc/uptime) rc=$(cat /out/rc)"
umount /host/tmp/hilvm
sync
poweroff -f
