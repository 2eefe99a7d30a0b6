#!/usr/bin/env bash
# Installs what rtobd needs on a fresh Debian 12 machine; skips what is already there.
# The Rust toolchain itself (cargo, rustfmt, clippy) must already be installed.
set -euo pipefail

need_apt=()
[ -f /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf ] || need_apt+=(fonts-dejavu-core)
# The test of `rtobctl top` runs it in a terminal as a person would: under tmux.
command -v tmux >/dev/null || need_apt+=(tmux)
if [ ${#need_apt[@]} -gt 0 ]; then
    if [ "$(id -u)" -eq 0 ]; then
        echo "setup: installing ${need_apt[*]}"
        apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need_apt[@]}"
    else
        echo "setup: missing ${need_apt[*]} (fonts: plots have no text; tmux: the live-view test fails); run as root to install" >&2
    fi
fi

for tool in cargo rustfmt cargo-clippy; do
    command -v "$tool" >/dev/null || { echo "setup: $tool not found; install the Rust toolchain (rustup) first" >&2; exit 1; }
done
