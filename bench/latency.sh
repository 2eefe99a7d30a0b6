#!/usr/bin/env bash
# Wake-up latency of rtobd's real-time loop against cyclictest, in the same run, at the
# same priority (SCHED_FIFO 80), interval and CPU, idle and with stress-ng loading the
# other core (CPU; memory and cache), at 1 and 4 kHz. Each variant runs SECONDS in all,
# in BLOCKS interleaved blocks (cyclictest, then each rtobd variant, then again), so
# that the host's drift over the run falls on every variant alike.
#
# Variants (all on the same CPU, the last one):
#   cyclictest       cyclictest -m -p 80 -a CPU -i PERIOD -h (its own histogram)
#   rtobd sleep      bench/wake.rs sleep: rtobd's sleep and clock read alone
#   rtobd cycle      bench/wake.rs cycle: the daemon's Cycle over the simulated bus, no
#                    other threads (its simulation's time before each sleep reported)
#   rtobd daemon     the daemon process (config/sim.toml at 1 kHz,
#                    bench/config/pair-4khz.toml at 4 kHz), cpu-affinity = [CPU]: its
#                    other threads (telemetry publisher, control server, main) anywhere
#   daemon, others elsewhere   the same, the process started on the other CPUs
#                    (taskset), so only its real-time thread runs on CPU
# Quantiles are read the same way for all: the upper edge of the 1 us bucket.
#
# Usage: bench/latency.sh [SECONDS] [RATES] [LOADS] [OUT_DIR]
#   defaults: 60, "1000 4000", "idle cpu memory", bench/out/latency
# Prints Markdown to stdout, progress to stderr; aggregated histograms in OUT_DIR.
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-60}
rates=${2:-1000 4000}
loads=${3:-idle cpu memory}
out=${4:-bench/out/latency}
blocks=${BLOCKS:-4}
block=$(( (secs + blocks - 1) / blocks ))
ncpu=$(nproc)
[ "$ncpu" -ge 2 ] || { echo "latency.sh: needs 2 CPUs (one measured, one loaded)" >&2; exit 1; }
cpu=$((ncpu - 1))
if [ "$cpu" -eq 1 ]; then others=0; else others=0-$((cpu - 1)); fi
say() { echo "latency: $*" >&2; }
# shellcheck source=bench/lib.sh
. bench/lib.sh
bench_need cyclictest rt-tests
bench_need stress-ng stress-ng
cargo build --release --quiet --bin rtobd --bin rtobctl
wake=$(bench_executable wake)
[ -x "$wake" ] || { echo "latency.sh: could not build bench/wake.rs" >&2; exit 1; }
mkdir -p "$out"
work=$(mktemp -d /dev/shm/rtobd-latency.XXXXXX)
load_pid=
cleanup() { if [ -n "$load_pid" ]; then kill "$load_pid" 2>/dev/null || true; fi; rm -rf "$work"; }
trap cleanup EXIT

# One block of one variant; each appends histogram lines to its file.
run_cyclictest() { # rate file
    bench_cyclictest -m -p 80 -a "$cpu" -i $((1000000 / $1)) -D "${block}s" >>"$2"
}
run_wake() { # variant rate file
    "$wake" "$1" "$2" "$cpu" "$block" "$work/w.txt"
    grep -v '^#' "$work/w.txt" >>"$3"
    sed -n -e 's/^# sim-made-late \([0-9]*\) overruns \([0-9]*\)/\1 \2/p' -e 's/^# \(faulted\)-after \([0-9]*\)/\1 \2/p' "$work/w.txt" >>"$3.late"
}
run_daemon() { # prefix rate file
    local src=config/sim.toml
    [ "$2" = 4000 ] && src=bench/config/pair-4khz.toml
    bench_config "$src" "$work" "latency-$$" "cpu-affinity = [$cpu]\nrequire-realtime = true" >"$work/d.toml"
    rm -f "$work/h.txt"
    # shellcheck disable=SC2086
    $1 ./target/release/rtobd --config "$work/d.toml" --duration "$block" \
        --latency-histogram "$work/h.txt" >/dev/null 2>"$work/d.log" ||
        { cat "$work/d.log" >&2; echo "latency.sh: rtobd failed" >&2; exit 1; }
    grep -v '^#' "$work/h.txt" >>"$3"
}

variants=(cyclictest sleep cycle daemon isolated)
label() {
    case $1 in
        cyclictest) echo "cyclictest" ;; sleep) echo "rtobd sleep alone (bench/wake.rs)" ;;
        cycle) echo "rtobd cycle, no other threads (bench/wake.rs)" ;;
        daemon) echo "**rtobd daemon**" ;; isolated) echo "rtobd daemon, other threads on CPU $others" ;;
    esac
}

echo "## Wake-up latency against cyclictest (\`bench/latency.sh $secs\`)"
echo
echo "$(date -u +%Y-%m-%dT%H:%MZ); SCHED_FIFO 80, memory locked, every variant on CPU $cpu;"
echo "$secs s per variant in $blocks interleaved blocks of $block s; loads pinned to CPU $others."
echo "Quantiles at the upper edge of 1 us buckets, us. Ratios: the variant against cyclictest."
total=0
for rate in $rates; do for load in $loads; do total=$((total + 1)); done; done
k=0
for rate in $rates; do
    for load in $loads; do
        k=$((k + 1))
        tag="$rate-$load"
        for v in "${variants[@]}"; do : >"$out/$tag-$v.txt"; : >"$out/$tag-$v.txt.late"; done
        case $load in
            idle) load_pid= ;;
            cpu) stress-ng --taskset "$others" --cpu 1 --quiet & load_pid=$! ;;
            memory) stress-ng --taskset "$others" --vm 1 --vm-bytes 512M --cache 1 --quiet & load_pid=$! ;;
        esac
        for b in $(seq "$blocks"); do
            say "[$k/$total] $rate Hz, $load: block $b of $blocks (${block} s x ${#variants[@]})"
            run_cyclictest "$rate" "$out/$tag-cyclictest.txt"
            run_wake sleep "$rate" "$out/$tag-sleep.txt"
            run_wake cycle "$rate" "$out/$tag-cycle.txt"
            run_daemon "" "$rate" "$out/$tag-daemon.txt"
            run_daemon "taskset -c $others" "$rate" "$out/$tag-isolated.txt"
        done
        if [ -n "$load_pid" ]; then kill "$load_pid" 2>/dev/null || true; wait "$load_pid" 2>/dev/null || true; load_pid=; fi
        period_us=$((1000000 / rate))
        echo
        echo "### $rate Hz, $load"
        echo
        echo "| variant | wake-ups | >= 1 period late | p50 | p99 | p99.9 | max | p50 ratio | p99 ratio | p99.9 ratio |"
        echo "|---|---|---|---|---|---|---|---|---|---|"
        ct="$out/$tag-cyclictest.txt"
        c50=$(bench_q "$ct" wake 0.5) c99=$(bench_q "$ct" wake 0.99) c999=$(bench_q "$ct" wake 0.999)
        for v in "${variants[@]}"; do
            f="$out/$tag-$v.txt"
            a50=$(bench_q "$f" wake 0.5) a99=$(bench_q "$f" wake 0.99) a999=$(bench_q "$f" wake 0.999)
            echo "| $(label "$v") | $(bench_count "$f" wake) | $(bench_late "$f" "$period_us") | $a50 | $a99 | $a999 | $(bench_q "$f" wake 1) | $(bench_ratio "$a50" "$c50") | $(bench_ratio "$a99" "$c99") | $(bench_ratio "$a999" "$c999") |"
        done
        cy="$out/$tag-cycle.txt" dm="$out/$tag-daemon.txt"
        made_late=$(awk '$1 != "faulted" { t += $1 } END { print t + 0 }' "$cy.late")
        echo
        faults=$(grep -c '^faulted' "$cy.late" || true)
        echo "rtobd cycle: the simulated drives' time before each sleep p50 $(bench_q "$cy" sim 0.5) us, p99 $(bench_q "$cy" sim 0.99) us; it made $made_late of $(bench_count "$cy" wake) sleeps late; blocks whose drives faulted (a host stall past their watchdog; the block went on in fault-stop): $faults of $blocks."
        echo "rtobd daemon: compute (wake to commands sent) p50 $(bench_q "$dm" compute 0.5) us, p99 $(bench_q "$dm" compute 0.99) us, max $(bench_q "$dm" compute 1) us of a $period_us us period."
    done
done
