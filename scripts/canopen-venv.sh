#!/usr/bin/env bash
# Makes (once) a Python venv with python-canopen for the vcan suite's standard-master
# test (tests/canopen/basenode402_master.py) and prints its interpreter's path.
# The venv lives beside vcan-run's, in ~/.cache/rtobd-vcan (RTOBD_VCAN_CACHE), which the
# emulated VM shares with the host.
set -euo pipefail
cache=${RTOBD_VCAN_CACHE:-${XDG_CACHE_HOME:-${HOME:-/root}/.cache}/rtobd-vcan}
venv=$cache/canopen-venv
version=2.3.0
if ! "$venv/bin/python" -c "import canopen, sys; sys.exit(canopen.__version__ != '$version')" 2>/dev/null; then
    mkdir -p "$cache"
    rm -rf "$venv"
    if ! python3 -m venv "$venv" >/dev/null 2>&1; then
        # Debian's own python3 needs python3-venv for ensurepip.
        if [ "$(id -u)" -eq 0 ] && ! dpkg-query -W -f='${Status}' python3-venv 2>/dev/null | grep -q 'install ok installed'; then
            DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >/dev/null
        fi
        rm -rf "$venv"
        /usr/bin/python3 -m venv "$venv" >/dev/null
    fi
    "$venv/bin/pip" install -q --disable-pip-version-check "canopen==$version" >&2
    echo "canopen-venv: installed python-canopen $version in $venv" >&2
fi
echo "$venv/bin/python"
