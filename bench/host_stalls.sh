#!/usr/bin/env bash
# Host stalls against the simulated pair in bilateral: which faults a stall of the
# real-time thread latches, with the joints on the host's clock (sim-mode = "realtime",
# what hardware does) and with them paced (sim-mode = "paced", config/sim.toml).
# Usage: bench/host_stalls.sh [RTOBD_BIN] [RTOBCTL_BIN]  (default: target/release)
set -euo pipefail
cd "$(dirname "$0")/.."
rtobd=${1:-target/release/rtobd}
rtobctl=${2:-target/release/rtobctl}
reps=${REPS:-5}
printf '| sim-mode | stall ms | runs | faults latched (kinds) |\n|---|---|---|---|\n'
for mode in realtime paced; do
    dir=$(mktemp -d)
    sed -e "s|/dev/shm/rtobd-sim/control.sock|$dir/control.sock|" \
        -e "s|^sim-mode = .*|sim-mode = \"$mode\"|" config/sim.toml > "$dir/sim.toml"
    printf '\n[ipc]\nestimate-service = "stall-%s/estimate"\nstatus-service = "stall-%s/status"\n' "$mode" "$mode" >> "$dir/sim.toml"
    RTOBD_DEBUG_COMMANDS=1 "$rtobd" --config "$dir/sim.toml" 2>"$dir/log" &
    pid=$!
    ctl() { "$rtobctl" --socket "$dir/control.sock" "$@"; }
    for _ in $(seq 50); do ctl status >/dev/null 2>&1 && break; sleep 0.2; done
    sleep 1
    for ms in 20 50 100 200; do
        faults=0 kinds=""
        for _ in $(seq "$reps"); do
            ctl clear-fault >/dev/null 2>&1 || true
            sleep 0.5
            ctl mode bilateral >/dev/null 2>&1 || true
            sleep 1
            ctl debug-stall "$ms" >/dev/null
            sleep 0.5
            f=$(ctl status | sed -n 's/^faults: //p')
            if [ "$f" != "none" ]; then faults=$((faults + 1)); kinds="$kinds${kinds:+; }$f"; fi
        done
        printf '| %s | %s | %s | %s%s |\n' "$mode" "$ms" "$reps" "$faults" "${kinds:+ ($kinds)}"
    done
    kill -TERM "$pid"; wait "$pid" || true
    rm -rf "$dir"
done
