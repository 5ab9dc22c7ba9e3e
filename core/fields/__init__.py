"""Layered fields: state, parameters, the growth loop and its two backends.

``get_backend`` is the one place a backend is chosen: ``auto`` takes OpenCL when a device
works (logging which) and falls back to the numpy reference with a log line saying why.
"""

from __future__ import annotations

import logging

from ..errors import BackendError, ParameterError
from .params import GrowthParams
from .problem import GrowthProblem
from .state import FieldState, Pins
from .stepping import GrowthRun, grow_fields

log = logging.getLogger("tessera")

BACKENDS = ("auto", "opencl", "numpy")

__all__ = ["BACKENDS", "FieldState", "GrowthParams", "GrowthProblem", "GrowthRun", "Pins", "get_backend", "grow_fields"]


def get_backend(name: str = "auto"):
    """A backend object by name: 'auto', 'opencl' or 'numpy'."""
    if name not in BACKENDS:
        raise ParameterError(f"--backend must be one of {', '.join(BACKENDS)}, got {name!r}")
    if name == "numpy":
        from .numpy_backend import NumpyBackend

        return NumpyBackend()
    try:
        from .opencl_backend import OpenCLBackend

        backend = OpenCLBackend()
        backend._kernel(GrowthParams().slots)  # compile now so a broken driver shows up here
        return backend
    except BackendError as exc:
        if name == "opencl":
            raise
        from .numpy_backend import NumpyBackend

        log.warning("OpenCL unavailable (%s); using the numpy reference backend", exc)
        return NumpyBackend()
