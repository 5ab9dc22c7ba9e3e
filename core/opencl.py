"""OpenCL devices shared by the growth kernels (core.fields) and the distance kernel (core.geometry):
pyopencl imported on first use, the device list, and the device choice."""

from __future__ import annotations

import os

from .errors import BackendError


def import_cl():
    """The pyopencl module; BackendError saying what to install when it is missing."""
    try:
        import pyopencl as cl  # noqa: PLC0415 - optional dependency, imported when used
    except Exception as exc:  # noqa: BLE001
        raise BackendError(
            f"the OpenCL backend needs pyopencl ({exc}); install it with 'pip install pyopencl' "
            "and a driver such as 'apt-get install pocl-opencl-icd', or use --backend numpy"
        ) from exc
    return cl


def list_devices() -> list[tuple[str, str]]:
    """(platform name, device name) of every OpenCL device found; empty if none."""
    try:
        cl = import_cl()
        return [(p.name, d.name) for p in cl.get_platforms() for d in p.get_devices()]
    except Exception:  # noqa: BLE001 - no platform at all is not an error here
        return []


def pick_device(cl):
    """GPU first, then any other device; ``TESSERA_OPENCL_DEVICE`` (substring) overrides."""
    try:
        platforms = cl.get_platforms()
    except Exception as exc:  # noqa: BLE001
        raise BackendError(f"no OpenCL platform found ({exc}); install pocl-opencl-icd or use --backend numpy") from exc
    devices = [d for p in platforms for d in p.get_devices()]
    if not devices:
        raise BackendError("OpenCL platforms have no devices; install pocl-opencl-icd or use --backend numpy")
    wanted = os.environ.get("TESSERA_OPENCL_DEVICE")
    if wanted:
        match = [d for d in devices if wanted.lower() in d.name.lower()]
        if not match:
            names = ", ".join(d.name for d in devices)
            raise BackendError(f"TESSERA_OPENCL_DEVICE={wanted!r} matches none of: {names}")
        return match[0]
    gpus = [d for d in devices if d.type & cl.device_type.GPU]
    return (gpus or devices)[0]
