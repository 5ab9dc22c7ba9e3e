#!/bin/sh
# Install what Tessera needs on Debian 12/13 (run as root), idempotently:
#   apt: FreeCAD's Python modules and freecadcmd, CalculiX (ccx, for tessera analyse), pocl (CPU OpenCL), Xvfb, python3-venv
#   a venv at .venv built from the system Python that FreeCAD was built for, with Tessera in it.
# A second run checks and skips in seconds.
set -eu
cd "$(dirname "$0")/.."

APT_PACKAGES="freecad-python3 calculix-ccx pocl-opencl-icd ocl-icd-libopencl1 xvfb xauth python3-venv python3-pip"
missing=""
for p in $APT_PACKAGES; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
    echo "setup: installing Debian packages:$missing"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends $missing
fi

if [ ! -x .venv/bin/python ]; then
    echo "setup: creating .venv from /usr/bin/python3 ($(/usr/bin/python3 --version))"
    /usr/bin/python3 -m venv .venv
fi

stamp=.venv/.tessera-install-stamp
want="$(cat pyproject.toml | sha256sum | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
    echo "setup: installing Tessera and its Python packages into .venv"
    log=.venv/tessera-pip.log
    if ! { .venv/bin/python -m pip install --upgrade pip && .venv/bin/python -m pip install -e '.[all]'; } >"$log" 2>&1; then
        tail -n 30 "$log" >&2
        echo "setup: pip install failed; the full log is in $log" >&2
        exit 1
    fi
    echo "$want" > "$stamp"
fi
echo "setup: ready ($(.venv/bin/python --version), $(.venv/bin/tessera --version))"
