#!/usr/bin/env bash
# make test-vcan: the SocketCAN tests against a real vcan0. Directly where the host kernel has
# vcan; otherwise in a throw-away VM with a stock Debian kernel (../shared/vcan-vm.md): the guest
# sees this file system, runs the tests with the project's venv, and writes the log back.
set -uo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
PY="$ROOT/.venv/bin/python"
TESTS="tests/vcan"

if ip link show vcan0 >/dev/null 2>&1 || { modprobe vcan 2>/dev/null && ip link add dev vcan0 type vcan 2>/dev/null; }; then
  ip link set up vcan0 2>/dev/null || true
  echo "vcan0 on the host: running the SocketCAN tests directly"
  ACU_VCAN=1 "$PY" -m pytest -q -p no:cacheprovider "$TESTS"
  exit $?
fi

echo "the host kernel has no CAN: booting a VM with a stock Debian kernel (about 1-2 minutes)"
if ! command -v qemu-system-x86_64 >/dev/null || ! ls /boot/vmlinuz-* >/dev/null 2>&1 || ! command -v busybox >/dev/null; then
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
    qemu-system-x86 linux-image-amd64 busybox-static || { echo "cannot install the VM packages"; exit 1; }
fi
[ -x "$ROOT/.venv/bin/vng" ] || "$PY" -m pip install -q virtme-ng || { echo "cannot install virtme-ng"; exit 1; }
export PATH="$ROOT/.venv/bin:$PATH"  # vng runs virtme-run from the venv
KERNEL=$(ls /boot/vmlinuz-* | sort -V | tail -n1)
OUT=$(mktemp -d)
# numba's cache must be writable inside the guest: point it at the rw folder
GUEST="cd $ROOT && modprobe vcan && ip link add dev vcan0 type vcan && ip link set up vcan0 && \
  NUMBA_CACHE_DIR=$OUT/numba ACU_VCAN=1 HOME=$OUT $PY -m pytest -q -p no:cacheprovider $TESTS > $OUT/log.txt 2>&1; \
  echo \$? > $OUT/rc"
# the emulated VM (no KVM here) ran the 13 tests in 1322 s on a busy day: room to spare
timeout 3000 "$ROOT/.venv/bin/vng" --run "$KERNEL" --disable-kvm --user root --memory 4G --cpus 2 \
  --rwdir "$OUT" --exec "$GUEST" > "$OUT/vng.txt" 2>&1
vng_rc=$?
cat "$OUT/log.txt" 2>/dev/null || { echo "no test log from the VM (vng exit $vng_rc):"; tail -n 40 "$OUT/vng.txt"; }
rc=$(cat "$OUT/rc" 2>/dev/null || echo 1)
exit "$rc"
