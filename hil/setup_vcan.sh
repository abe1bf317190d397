#!/bin/sh
# Create and bring up a virtual SocketCAN interface (default vcan0) on a robot computer or CI host.
# Needs root (or CAP_NET_ADMIN) and a kernel with CONFIG_CAN_VCAN. Idempotent.
#   sudo hil/setup_vcan.sh [IFACE]
set -eu
iface="${1:-vcan0}"
if ! ip link show "$iface" >/dev/null 2>&1; then
    modprobe vcan 2>/dev/null || true   # built in or already loaded: fine
    ip link add dev "$iface" type vcan
fi
ip link set up "$iface"
ip -details link show "$iface"
