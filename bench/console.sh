#!/usr/bin/env bash
# The whole console (config/console.toml: 28 axes, 14 pairs, 4 buses) on the built-in
# simulation at 1 kHz, next to cyclictest on the same machine in the same run (one after
# the other, each alone, both SCHED_FIFO 80 at 1 ms): overruns (wake-ups a period or more
# late) of both, rtobd's wake-up latency and compute time per cycle and per axis.
# Usage: bench/console.sh [seconds]   (default 60). Prints a Markdown table.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
if ! command -v cyclictest >/dev/null; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq rt-tests >/dev/null
fi
cargo build --release --quiet --bin rtobd --bin rtobctl
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

echo "cyclictest, ${secs} s ..." >&2
cyclictest -m -p 80 -i 1000 -D "${secs}s" -q -h 20000 > "$work/cyclictest.txt" 2>/dev/null || true
ct=$(awk '
    /^[0-9]+/ { b = $1 + 0; n += $2; c[b] = $2; if (b > last) last = b; if (b >= 1000) over += $2 }
    /# Max Latencies/ { max = $4 }
    END {
        split("0.5 0.99 0.999", q, " "); s = 0; k = 1
        for (i = 0; i <= last; i++) { s += c[i]; while (k <= 3 && s >= q[k] * n) { p[k] = i; k++ } }
        printf "%d | %d | %d | %d | %d | %d", n, over + 0, p[1], p[2], p[3], max
    }' "$work/cyclictest.txt")

echo "rtobd config/console.toml, ${secs} s ..." >&2
sed "s|/dev/shm/rtobd-console/control.sock|$work/control.sock|" config/console.toml > "$work/console.toml"
printf '\n[ipc]\nestimate-service = "bench-%s/estimate"\nstatus-service = "bench-%s/status"\n' $$ $$ >> "$work/console.toml"
./target/release/rtobd --config "$work/console.toml" --duration $((secs + 3)) > /dev/null 2> "$work/rtobd.log" &
pid=$!
# Start-up and enabling are not counted: the counters are read once the loop runs and
# again secs later, and the difference is the run.
for _ in $(seq 100); do
    before=$(./target/release/rtobctl --socket "$work/control.sock" stats 2>/dev/null) && break
    sleep 0.2
done
[ -n "${before:-}" ] || { cat "$work/rtobd.log" >&2; echo "rtobd did not start" >&2; exit 1; }
sleep "$secs"
after=$(./target/release/rtobctl --socket "$work/control.sock" stats)
wait "$pid" || true
field() { sed -n "s/^$1: \([0-9]*\).*/\1/p" <<<"$2"; }
cycles=$(( $(field cycles "$after") - $(field cycles "$before") ))
overruns=$(( $(field overruns "$after") - $(field overruns "$before") ))
lat=$(sed -n 's/^wake-up latency us: p50 \([0-9]*\) p90 \([0-9]*\) p99 \([0-9]*\) max \([0-9]*\)/\1 | \3 | \4/p' <<<"$after")
read -r c50 c99 cmax < <(sed -n 's/^compute time us: p50 \([0-9.]*\) p99 \([0-9.]*\) max \([0-9.]*\)/\1 \2 \3/p' <<<"$after")
per_axis() { awk -v t="$1" 'BEGIN { printf "%.2f", t / 28 }'; }

echo "| run ($(date -u +%Y-%m-%dT%H:%MZ), ${secs} s each, 1 kHz, SCHED_FIFO 80) | wake-ups | late >= 1 period | p50 us | p99 us | p99.9 us (rtobd: max) | max us |"
echo "|---|---|---|---|---|---|---|"
echo "| cyclictest | $ct |"
echo "| rtobd, console (28 axes, 4 buses) | $cycles | $overruns | $lat | |"
echo
echo "rtobd compute time per cycle (28 axes, sim bus and its 4 buses included; histogram since start): p50 $c50 us, p99 $c99 us, max $cmax us; per axis p50 $(per_axis "$c50") us, p99 $(per_axis "$c99") us."
grep -m1 "loop summary" "$work/rtobd.log" | sed 's/\x1b\[[0-9;]*m//g' || true
