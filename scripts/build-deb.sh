#!/usr/bin/env bash
# Build the Debian package (target/debian/rtobd_*.deb) and check what it installs.
# Installs cargo-deb from crates.io on first use.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v cargo-deb >/dev/null || cargo install cargo-deb --locked --quiet
# --lib: librtobd_reader.so (the Python reader's library) is the reader crate's cdylib.
cargo build --release --workspace --bins --lib
deb=$(cargo deb --no-build --quiet | tail -1)
echo "built $deb"
contents=$(dpkg-deb -c "$deb")
for f in ./usr/bin/rtobd ./usr/bin/rtobctl ./usr/bin/rtob-log ./usr/bin/vcan-sim ./lib/systemd/system/rtobd.service \
    ./lib/systemd/network/80-rtobd-can0.network ./usr/lib/sysusers.d/rtobd.conf ./usr/lib/tmpfiles.d/rtobd.conf \
    ./etc/rtobd/rtobd.toml ./usr/lib/rtobd/librtobd_reader.so ./usr/share/rtobd/read_estimates.py; do
    grep -q " $f\$" <<<"$contents" || { echo "package lacks $f" >&2; exit 1; }
done
info=$(dpkg-deb -I "$deb")
grep -q postinst <<<"$info" || { echo "package lacks its postinst" >&2; exit 1; }
echo "package contents checked"
