#!/bin/sh
# Install compas_slicer 0.7.0 (the nonplanar-paths peer of `tessera paths`) in a venv of its
# own, away from Tessera's (it pins numpy<=1.23.2 and pyclipper<1.3, which has no wheel here).
# Usage: sh bench/peers/compas_slicer_setup.sh [VENV]   (default /work/peers/compas-slicer)
# Idempotent: a venv where compas_slicer already imports is left alone.
set -eu
VENV="${1:-/work/peers/compas-slicer}"
PY="$VENV/bin/python"
if [ -x "$PY" ] && "$PY" -c "from compas_slicer.slicers import InterpolationSlicer" 2>/dev/null; then
    echo "compas_slicer already installed in $VENV"
    exit 0
fi
/usr/bin/python3 -m venv "$VENV"
"$PY" -m pip install --quiet --upgrade pip
"$PY" -m pip install --quiet "compas<2" "networkx<3.2" "numpy<=1.23.2" "progressbar2<4.4" \
    "libigl<2.5" attrs rdp
"$PY" -m pip install --quiet "pyclipper==1.4.0"
"$PY" -m pip install --quiet --no-deps "compas-slicer==0.7.0"
"$PY" -c "from compas_slicer.slicers import InterpolationSlicer; import compas_slicer; print('compas_slicer', compas_slicer.__version__, 'in', '$VENV')"
