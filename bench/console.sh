#!/usr/bin/env bash
# The whole console (config/console.toml: 28 axes, 14 pairs, 4 buses) on the built-in
# simulation at 1 kHz, next to cyclictest in the same run (one after the other, each
# alone, both SCHED_FIFO 80 at 1 ms on the same CPU): wake-ups a period or more late,
# wake-up latency, rtobd's compute time per cycle and per axis; then, in a second run,
# the real-time thread's system calls per cycle (strace -c on that thread alone for
# STRACE_S seconds: tracing slows the thread, so it is not the measured run).
# Usage: bench/console.sh [SECONDS] [STRACE_S]   (default 60, 10). Prints Markdown.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
strace_s=${2:-10}
# shellcheck source=bench/lib.sh
. bench/lib.sh
bench_need cyclictest rt-tests
bench_need strace strace
cargo build --release --quiet --bin rtobd --bin rtobctl
cpu=$(($(nproc) - 1))
work=$(mktemp -d /dev/shm/rtobd-console.XXXXXX)
trap 'rm -rf "$work"' EXIT

echo "console: cyclictest, ${secs} s ..." >&2
bench_cyclictest -m -p 80 -a "$cpu" -i 1000 -D "${secs}s" >"$work/ct.txt"

echo "console: rtobd config/console.toml, ${secs} s ..." >&2
bench_config config/console.toml "$work" "console-$$" "cpu-affinity = [$cpu]" >"$work/console.toml"
ctl() { ./target/release/rtobctl --socket "$work/control.sock" "$@"; }
start_daemon() { # DURATION [ARGS]: the console daemon in the background, once it answers
    ./target/release/rtobd --config "$work/console.toml" --duration "$1" "${@:2}" \
        >/dev/null 2>"$work/rtobd.log" &
    pid=$!
    for _ in $(seq 100); do ctl stats >/dev/null 2>&1 && break; sleep 0.2; done
    ctl stats >/dev/null || { cat "$work/rtobd.log" >&2; echo "console.sh: rtobd did not start" >&2; exit 1; }
}
start_daemon "$secs" --latency-histogram "$work/h.txt"
wait "$pid" || true
echo "console: strace -c on the real-time thread of a second run, ${strace_s} s ..." >&2
start_daemon $((strace_s + 5))
sleep 2
rt_tid=$(grep -l '^rtobd-rt$' /proc/"$pid"/task/*/comm | head -1 | cut -d/ -f5)
c0=$(ctl stats | sed -n 's/^cycles: //p')
timeout -s INT "$strace_s" strace -c -q -p "$rt_tid" -o "$work/strace.txt" || true
c1=$(ctl stats | sed -n 's/^cycles: //p')
wait "$pid" || true
traced=$((c1 - c0))

echo "## The whole console: 28 axes on 4 buses at 1 kHz (\`bench/console.sh $secs\`)"
echo
echo "$(date -u +%Y-%m-%dT%H:%MZ); $secs s each, SCHED_FIFO 80 on CPU $cpu; quantiles at the upper edge of 1 us buckets, us."
echo
echo "| run | wake-ups | >= 1 period late | p50 | p99 | p99.9 | max |"
echo "|---|---|---|---|---|---|---|"
for v in cyclictest rtobd; do
    f="$work/ct.txt"; [ $v = rtobd ] && f="$work/h.txt"
    echo "| $v | $(bench_count "$f" wake) | $(bench_late "$f" 1000) | $(bench_q "$f" wake 0.5) | $(bench_q "$f" wake 0.99) | $(bench_q "$f" wake 0.999) | $(bench_q "$f" wake 1) |"
done
h="$work/h.txt"
per_axis() { awk -v t="$1" 'BEGIN { printf "%.2f", t / 28 }'; }
c50=$(bench_q "$h" compute 0.5) c99=$(bench_q "$h" compute 0.99)
echo
echo "rtobd compute time per cycle (28 axes; the simulated drives' frame handling on the 4 buses included): p50 $c50 us, p99 $c99 us, max $(bench_q "$h" compute 1) us; per axis p50 $(per_axis "$c50") us, p99 $(per_axis "$c99") us."
echo
echo "System calls of the real-time thread, $traced cycles under strace (\`strace -c -p TID\`):"
echo
echo "| syscall | calls | per cycle |"
echo "|---|---|---|"
awk -v n="$traced" '$NF ~ /^[a-z_0-9]+$/ && $(NF-1) ~ /^[0-9]+$/ && $NF != "total" {
        calls = ($(NF-2) ~ /^[0-9]+$/ && NF >= 6) ? $(NF-2) : $(NF-1)
        printf "| %s | %d | %.2f |\n", $NF, calls, calls / (n > 0 ? n : 1) }' "$work/strace.txt"
