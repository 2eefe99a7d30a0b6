#!/usr/bin/env bash
# The soak's velocity-limit latches, reproduced: the built-in simulation in idle, an
# e-stop (fault-stop: damping, drives disabled, the simulated holding brakes engage),
# HOLD_S seconds stopped while the simulated hand keeps following its stroke against the
# braked master, clear-fault (drives re-enable in hold: the brakes release into gravity hold),
# then `mode bilateral` WAIT_S later. Prints each trial's faults one second after.
#
# Usage: bench/brake_release.sh [TRIALS] [HOLD_S] [WAIT_S]   (defaults 8, 15, 0.02)
set -euo pipefail
cd "$(dirname "$0")/.."
trials=${1:-8} hold_s=${2:-15} wait_s=${3:-0.02}
cargo build --release --quiet --bin rtobd --bin rtobctl
work=$(mktemp -d /dev/shm/rtobd-br.XXXX)
socket=$work/s/control.sock
sed -e "s|/dev/shm/rtobd-sim/control.sock|$socket|" config/sim.toml >"$work/sim.toml"
target/release/rtobd --config "$work/sim.toml" 2>"$work/daemon.log" &
daemon=$!
trap 'kill -TERM $daemon 2>/dev/null || true; wait $daemon 2>/dev/null || true; rm -rf "$work"' EXIT
ctl() { target/release/rtobctl --socket "$socket" "$@"; }
for _ in $(seq 50); do ctl status >/dev/null 2>&1 && break; sleep 0.2; done
latched=0
for t in $(seq "$trials"); do
    ctl mode idle >/dev/null; sleep 5
    ctl estop >/dev/null; sleep "$hold_s"
    ctl clear-fault >/dev/null; sleep "$wait_s"
    ctl mode bilateral >/dev/null; sleep 1
    f=$(ctl status | sed -n 's/^faults: //p')
    echo "trial $t: faults $f"
    if [ "$f" != none ]; then latched=$((latched + 1)); ctl clear-fault >/dev/null; sleep 3; fi
done
echo "latched in $latched of $trials trials (hold $hold_s s, bilateral $wait_s s after clear-fault)"
grep "FAULT" "$work/daemon.log" | grep -v "emergency" | sed 's/\x1b\[[0-9;]*m//g' | head -3
