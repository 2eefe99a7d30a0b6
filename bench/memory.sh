#!/usr/bin/env bash
# Memory of the daemon: allocations per steady-state cycle (tests/no_alloc.rs, a counting
# allocator around the full cycle with the daemon's real shared-memory telemetry sink),
# and the daemon process on its built-in simulation (config/sim.toml, 1 kHz) for SECONDS:
# resident memory once the loop runs and at the end, and page faults after start-up, of
# the real-time thread and of the whole process (/proc, minor and major).
# Usage: bench/memory.sh [SECONDS]   (default 600). Prints Markdown.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-600}
say() { echo "memory: $*" >&2; }
say "allocations per cycle (cargo test --release --test no_alloc) ..."
allocs=$(cargo test --release --quiet --test no_alloc 2>&1 | sed -n 's/^test result: ok\. \([0-9]*\) passed; 0 failed.*/0 (its \1 tests pass)/p' | tail -1)
[ -n "$allocs" ] || { echo "memory.sh: tests/no_alloc.rs failed: the cycle allocates" >&2; exit 1; }
cargo build --release --quiet --bin rtobd --bin rtobctl
work=$(mktemp -d /dev/shm/rtobd-memory.XXXXXX)
pid=
trap '[ -n "$pid" ] && kill "$pid" 2>/dev/null; rm -rf "$work"' EXIT
sed "s|^command-socket = .*|command-socket = \"$work/control.sock\"|" config/sim.toml >"$work/sim.toml"
printf '\n[ipc]\nestimate-service = "memory-%s/estimate"\nstatus-service = "memory-%s/status"\n' $$ $$ >>"$work/sim.toml"
./target/release/rtobd --config "$work/sim.toml" --duration $((secs + 30)) >/dev/null 2>"$work/d.log" &
pid=$!
ctl() { ./target/release/rtobctl --socket "$work/control.sock" "$@"; }
for _ in $(seq 100); do ctl status 2>/dev/null | grep -q '^mode: bilateral' && break; sleep 0.2; done
ctl status | grep -q '^mode: bilateral' || { cat "$work/d.log" >&2; echo "memory.sh: the daemon did not reach bilateral" >&2; exit 1; }
sleep 2 # start-up done: the drives enabled, the pair aligned
rt_tid=$(grep -l '^rtobd-rt$' /proc/"$pid"/task/*/comm | head -1 | cut -d/ -f5)
[ -n "$rt_tid" ] || { echo "memory.sh: no rtobd-rt thread" >&2; exit 1; }
rss() { awk '/^VmRSS/ { print $2 }' /proc/"$pid"/status; }
faults() { awk '{ print $10, $12 }' "$1"; } # minflt majflt
cycles() { ctl stats | sed -n 's/^cycles: //p'; }
rss0=$(rss) rt0=$(faults /proc/"$pid"/task/"$rt_tid"/stat) all0=$(faults /proc/"$pid"/stat) c0=$(cycles)
locked=$(awk '/^VmLck/ { print $2 }' /proc/"$pid"/status)
rss_max=$rss0
for ((t = 0; t < secs; t += 10)); do
    sleep 10
    r=$(rss); [ "$r" -gt "$rss_max" ] && rss_max=$r
    [ $((t % 60)) = 50 ] && say "$((t + 10)) of $secs s, RSS $r KiB"
done
rss1=$(rss) rt1=$(faults /proc/"$pid"/task/"$rt_tid"/stat) all1=$(faults /proc/"$pid"/stat) c1=$(cycles)
read -r rtmin0 rtmaj0 <<<"$rt0"; read -r rtmin1 rtmaj1 <<<"$rt1"
read -r allmin0 allmaj0 <<<"$all0"; read -r allmin1 allmaj1 <<<"$all1"
echo "## Memory (\`bench/memory.sh $secs\`)"
echo
echo "| measure | value |"
echo "|---|---|"
echo "| allocations on the cycle's thread, steady state (\`tests/no_alloc.rs\`: 20000 controller steps; 5000 full cycles over the simulated bus with the daemon's shared-memory telemetry sink; each asserts 0) | $allocs |"
echo "| resident memory, loop running / after $secs s / max | $rss0 / $rss1 / $rss_max KiB |"
echo "| memory locked (VmLck) | $locked KiB |"
echo "| page faults of the real-time thread in $secs s ($((c1 - c0)) cycles), minor / major | $((rtmin1 - rtmin0)) / $((rtmaj1 - rtmaj0)) |"
echo "| page faults of the whole process in $secs s, minor / major | $((allmin1 - allmin0)) / $((allmaj1 - allmaj0)) |"
