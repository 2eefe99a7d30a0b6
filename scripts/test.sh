#!/usr/bin/env bash
# The whole test suite: formatting, lints, unit and integration tests, and a smoke run of
# the experiment command. CI runs exactly this (.ci/run).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy"
cargo clippy --workspace --all-targets -- -D warnings
echo "== cargo test"
cargo test --workspace
echo "== fuzzing: each coverage-guided target for 10 s, fixed seed (scripts/fuzz.sh, nightly)"
fuzz_rc=0
FUZZ_SEED=1 bash scripts/fuzz.sh 10 || fuzz_rc=$?
if [ "$fuzz_rc" = 77 ]; then
    echo "fuzzing SKIPPED (reason above): not counted as passed; the stable short run above ran"
elif [ "$fuzz_rc" != 0 ]; then
    exit "$fuzz_rc"
fi
echo "== tests that need root (another user serving a fake control socket)"
if [ "$(id -u)" = 0 ]; then
    cargo test --test daemon_process -- --ignored
else
    echo "not root: the ignored root-only tests stay skipped (listed as ignored above)"
fi
echo "== vcan suite: rtobd's bus layer and cycle against vcan-sim over a real vcan0"
cargo build --release --workspace --bins
vcan_test=$(cargo test --features vcan --test vcan --no-run 2>&1 | sed -n 's/.*Executable tests\/vcan.rs (\(.*\))/\1/p')
test -x "$vcan_test" || { echo "vcan test binary not found" >&2; exit 1; }
RTOBD_CANOPEN_PYTHON=$(bash scripts/canopen-venv.sh)
RTOBD_VCAN_SIM="$PWD/target/release/vcan-sim" RTOBD_BIN="$PWD/target/release/rtobd" \
    RTOBCTL_BIN="$PWD/target/release/rtobctl" RTOBD_CANOPEN_PYTHON="$RTOBD_CANOPEN_PYTHON" \
    bash scripts/vcan-run.sh "$vcan_test" --test-threads=1
echo "== shared memory across processes and languages: Python reader, rtob-log CSV/MCAP, mcap package check"
VENV="$HOME/.cache/rtobd-ipc-venv" bash examples/python/run_e2e.sh
echo "== systemd unit: systemd-analyze verify"
if command -v systemd-analyze >/dev/null; then
    unit_dir=$(mktemp -d)
    sed "s|/usr/bin/rtobd|$PWD/target/release/rtobd|" systemd/rtobd.service > "$unit_dir/rtobd.service"
    systemd-analyze verify "$unit_dir/rtobd.service"
    rm -rf "$unit_dir"
else
    echo "systemd-analyze not installed: skipped"
fi
echo "== Debian package"
bash scripts/build-deb.sh
echo "== the package under a real systemd: Debian 12 booted with systemd-nspawn"
systemd_rc=0
bash scripts/systemd-test.sh || systemd_rc=$?
if [ "$systemd_rc" = 77 ]; then
    echo "systemd test SKIPPED (reason above): not counted as passed"
elif [ "$systemd_rc" != 0 ]; then
    exit "$systemd_rc"
fi
echo "== experiment smoke run (short duration, into a temporary directory)"
out=$(mktemp -d)
cargo run --release --quiet --bin rtobd -- experiment --duration 1.5 --out "$out" >/dev/null
test -s "$out/table.md" && ls "$out"/*.png >/dev/null
rm -rf "$out"
echo "== all checks passed"
