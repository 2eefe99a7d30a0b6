#!/usr/bin/env bash
# Soak: the daemon on its built-in simulation (config/sim.toml, paced) for a long run, with
# a reader recording every sample, periodic mode changes and injected faults (an e-stop and
# a stall of the real-time thread, each followed by clear-fault and bilateral again).
# Every minute one row: cycles, overruns, faults seen since the last row, RSS; at the end
# the totals and the reader's drops. The real-time thread is pinned to the last CPU.
# Usage: bench/soak.sh [SECONDS] [RTOBD_BIN] [RTOBCTL_BIN] [RTOB_LOG_BIN]
#        (default 3600 s, target/release binaries)
set -euo pipefail
cd "$(dirname "$0")/.."
duration=${1:-3600}
rtobd=${2:-target/release/rtobd}
rtobctl=${3:-target/release/rtobctl}
rtoblog=${4:-target/release/rtob-log}
dir=$(mktemp -d /dev/shm/rtobd-soak.XXXXXX)  # a RAM file system, as the shared memory should be
tag=soak-$$
# The real-time thread on the last CPU, as a console's config pins it (config/rtobd.toml).
rt_cpu=$(( $(nproc) - 1 ))
sed -e "s|^command-socket = \"/dev/shm/rtobd-sim/control.sock\"|command-socket = \"$dir/control.sock\"\ncpu-affinity = [$rt_cpu]|" \
    config/sim.toml >"$dir/sim.toml"
grep -q "^cpu-affinity = \[$rt_cpu\]" "$dir/sim.toml" || { echo "soak: config/sim.toml's command-socket line changed" >&2; exit 1; }
printf '\n[ipc]\nestimate-service = "%s/estimate"\nstatus-service = "%s/status"\n' "$tag" "$tag" >>"$dir/sim.toml"
RTOBD_DEBUG_COMMANDS=1 "$rtobd" --config "$dir/sim.toml" 2>"$dir/daemon.log" &
daemon=$!
ctl() { "$rtobctl" --socket "$dir/control.sock" "$@"; }
for _ in $(seq 50); do ctl status >/dev/null 2>&1 && break; sleep 0.2; done
"$rtoblog" --socket "$dir/control.sock" --service "$tag/estimate" --status-service "$tag/status" --duration "$duration" \
    2>"$dir/reader.log" &
reader=$!
trap 'kill -TERM $daemon $reader 2>/dev/null || true; rm -rf "$dir"' EXIT
stat() { ctl stats | sed -n "s/^$1: \([0-9]*\).*/\1/p"; }
rss_kb() { ps -o rss= -p "$daemon" | tr -d ' '; }
rss0=$(rss_kb)
rss_max=$rss0
injected=0 unexpected=0
printf '| min | cycles | overruns | mode | faults this minute | RSS KiB |\n|---|---|---|---|---|---|\n'
start=$(date +%s)
minute=0
modes=(hold bilateral idle bilateral)
while [ $(( $(date +%s) - start )) -lt "$duration" ]; do
    seen=""
    for step in 0 1 2 3; do
        # Every 15 s: the next mode; at the half minute of odd minutes, a fault.
        ctl mode "${modes[$step]}" >/dev/null 2>&1 || true
        if [ "$step" = 2 ]; then
            if [ $((minute % 4)) = 1 ]; then
                ctl estop >/dev/null; injected=$((injected + 1)); want=estop
            elif [ $((minute % 4)) = 3 ]; then
                ctl debug-stall 300 >/dev/null; want=stall
            else
                want=
            fi
        fi
        sleep 15
        f=$(ctl status | sed -n 's/^faults: //p')
        if [ "$f" != none ]; then
            seen="$seen${seen:+; }$f"
            case "$f" in
                "emergency stop") ;;
                *) unexpected=$((unexpected + 1)) ;;
            esac
            ctl clear-fault >/dev/null 2>&1 || true
        fi
        [ $(( $(date +%s) - start )) -ge "$duration" ] && break
    done
    minute=$((minute + 1))
    rss=$(rss_kb)
    [ "$rss" -gt "$rss_max" ] && rss_max=$rss
    printf '| %s | %s | %s | %s | %s | %s |\n' "$minute" "$(stat cycles)" "$(stat overruns)" \
        "$(ctl status | sed -n 's/^mode: //p')" "${seen:-none}" "$rss"
done
wait "$reader" || true
echo
echo "daemon: $(ctl stats | grep -E '^(cycles|overruns|wake-up latency)' | tr '\n' ';')"
echo "faults: $injected e-stops injected, $unexpected other faults latched"
echo "RSS KiB: start $rss0, max $rss_max, end $(rss_kb)"
echo "reader: $(grep -E 'samples|drops' "$dir/reader.log" | tail -2 | tr '\n' ' ')"
