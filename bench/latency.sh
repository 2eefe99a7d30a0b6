#!/usr/bin/env bash
# Wake-up latency of rtobd's real-time loop against cyclictest on the same machine, in
# the same run (one after the other, each alone): both at SCHED_FIFO 80, 1 kHz.
# Usage: bench/latency.sh [seconds]   (default 20). Prints a Markdown table.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-20}
if ! command -v cyclictest >/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq rt-tests >/dev/null
fi
cargo build --release --quiet --bin rtobd --bin rtobctl
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# cyclictest: one thread, 1 ms interval, histogram in 1 us buckets up to 10 ms.
cyclictest -m -p 80 -i 1000 -D "${secs}s" -q -h 10000 > "$work/cyclictest.txt" 2>/dev/null || true
ct=$(awk '
    /^[0-9]+/ { b = $1 + 0; n += $2; c[b] = $2; if (b > last) last = b }
    /# Max Latencies/ { max = $4 }
    END {
        split("0.5 0.9 0.99", q, " "); s = 0; k = 1
        for (i = 0; i <= last; i++) { s += c[i]; while (k <= 3 && s >= q[k] * n) { p[k] = i; k++ } }
        printf "%d | %d | %d | %d | %d", n, p[1], p[2], p[3], max
    }' "$work/cyclictest.txt")

# rtobd on its simulated drives, for the same time; its own histogram (1 us buckets).
sed "s|/dev/shm/rtobd-sim/control.sock|$work/control.sock|" config/sim.toml > "$work/sim.toml"
printf '\n[ipc]\nestimate-service = "bench-%s/estimate"\nstatus-service = "bench-%s/status"\n' $$ $$ >> "$work/sim.toml"
./target/release/rtobd --config "$work/sim.toml" --duration $((secs + 2)) > /dev/null 2> "$work/rtobd.log" &
pid=$!
sleep "$((secs + 1))"
stats=$(./target/release/rtobctl --socket "$work/control.sock" stats)
wait "$pid" || true
lat=$(sed -n 's/^wake-up latency us: p50 \([0-9]*\) p90 \([0-9]*\) p99 \([0-9]*\) max \([0-9]*\)/\1 | \2 | \3 | \4/p' <<<"$stats")
cycles=$(sed -n 's/^cycles: //p' <<<"$stats")
comp=$(sed -n 's/^compute time us: //p' <<<"$stats")
overruns=$(sed -n 's/^overruns: //p' <<<"$stats")

echo "| run ($(date -u +%Y-%m-%dT%H:%MZ), ${secs} s each, 1 kHz, SCHED_FIFO 80) | samples | p50 us | p90 us | p99 us | max us |"
echo "|---|---|---|---|---|---|"
echo "| cyclictest | $ct |"
echo "| rtobd wake-up | $cycles | $lat |"
echo
echo "rtobd compute time per cycle (2 axes, sim bus): $comp; overruns: $overruns"
