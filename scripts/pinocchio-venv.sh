#!/usr/bin/env bash
# Makes (once) a Python venv with Pinocchio (PyPI `pin`), the reference implementation
# that scripts/arm-reference.py runs, and prints its interpreter's path.
set -euo pipefail
cache=${XDG_CACHE_HOME:-${HOME:-/root}/.cache}/rtobd-pinocchio
venv=$cache/venv
version=4.1.0
if ! "$venv/bin/python" -c "import pinocchio, sys; sys.exit(pinocchio.__version__ != '$version')" 2>/dev/null; then
    mkdir -p "$cache"
    rm -rf "$venv"
    python3 -m venv "$venv" >/dev/null
    "$venv/bin/pip" install -q --disable-pip-version-check "pin==$version" >&2
    echo "pinocchio-venv: installed Pinocchio $version in $venv" >&2
fi
echo "$venv/bin/python"
