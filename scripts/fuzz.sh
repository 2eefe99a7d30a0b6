#!/usr/bin/env bash
# Coverage-guided fuzzing of every target in fuzz/ (cargo-fuzz + libFuzzer, nightly Rust):
# the bus codecs, the simulated drives' SDO/NMT/PDO paths, the configuration parser, the
# control-socket request parser, SocketCAN error frames. Each target's body is shared with
# the stable short run of the test suite (tests/fuzz_short.rs).
#
# Usage: scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]   (default 60 s, every target)
# Seeds: config/*.toml for config_text, a few requests for control_request; the corpus
# grows in fuzz/corpus/<target> (not committed). A failing input is left in
# fuzz/artifacts/<target>/; copy it to fuzz/regressions/<target>/ once fixed, and the
# short run replays it for ever. Prints per target: runs, corpus size, coverage, result.
# FUZZ_SEED=N fixes libFuzzer's seed (CI: the same inputs in the same order every run, as
# many as the time allows). Installs cargo-fuzz from crates.io on first use; needs a
# nightly toolchain (rustup); without one it prints SKIPPED and exits 77.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-60}
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(host_decoders sim_cia402_drive sim_mit_drive config_text control_request bus_error_frame)
if ! rustup run nightly rustc --version >/dev/null 2>&1; then
    echo "SKIPPED fuzzing: no nightly toolchain (rustup toolchain install nightly)"; exit 77
fi
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked --quiet
mkdir -p fuzz/corpus/config_text fuzz/corpus/control_request
cp config/*.toml fuzz/corpus/config_text/
for r in status stats estop clear-fault "mode bilateral" "identify-velocity master 12.5" "debug-stall 300"; do
    printf '%s' "$r" >"fuzz/corpus/control_request/$(printf '%s' "$r" | tr ' ' _)"
done
cargo +nightly fuzz build --sanitizer none --fuzz-dir fuzz >/dev/null 2>&1 \
    || cargo +nightly fuzz build --sanitizer none --fuzz-dir fuzz
failed=0
for t in "${targets[@]}"; do
    mkdir -p "fuzz/corpus/$t"
    log=$(mktemp)
    if cargo +nightly fuzz run --sanitizer none --fuzz-dir fuzz "$t" "fuzz/corpus/$t" -- \
        -max_total_time="$seconds" -max_len=4096 -print_final_stats=1 ${FUZZ_SEED:+-seed=$FUZZ_SEED} \
        >"$log" 2>&1; then
        result=ok
    else
        result="FAILED (input in fuzz/artifacts/$t/)"
        failed=$((failed + 1))
        grep -E "panicked|ERROR|Test unit written" "$log" | head -5
    fi
    runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
    cov=$(grep -oE 'cov: [0-9]+' "$log" | tail -1)
    printf '%-18s %10s runs in %4s s  corpus %5s  %-9s %s\n' "$t" "${runs:-?}" "$seconds" \
        "$(ls "fuzz/corpus/$t" | wc -l)" "${cov:-cov: ?}" "$result"
    rm -f "$log"
done
[ "$failed" = 0 ]
