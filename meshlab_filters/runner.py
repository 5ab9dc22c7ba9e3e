"""Run MeshLab-style pipelines that mix Tessera's filters with pymeshlab's native ones.

A script is a JSON list of filter calls, applied in order to one MeshSet::

    [
      {"filter": "apply_coord_laplacian_smoothing", "params": {"stepsmoothnum": 2}},
      {"filter": "tessellate", "params": {"cells": 30, "seed": 1}},
      {"filter": "relax", "params": {"iterations": 2}}
    ]

A Tessera filter (see ``python -m meshlab_filters --list``) is called as a function; any other
name must be a native pymeshlab filter and runs through ``ms.apply_filter(name, **params)``.
JSON has no pymeshlab value types, so native parameters are converted: ``{"percentage": 1.5}``
becomes ``PercentageValue(1.5)``, ``{"absolute": 0.2}`` (or ``{"pure": 0.2}``) ``PureValue(0.2)``,
``{"color": [r, g, b, a]}`` (0-255) ``Color``, and a list of numbers (or of lists) a numpy array.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from core.errors import TesseraError

from .filters import pymeshlab
from .registry import FilterParameterError, close_matches, load_all

_STEP_KEYS = ("filter", "params", "comment")


class ScriptError(TesseraError):
    """A script step is malformed, names an unknown filter, or its native filter failed."""


class UnknownFilterError(ScriptError, LookupError):
    """A step names neither a Tessera filter nor a pymeshlab one; the message lists close matches."""


def native_filters() -> list[str]:
    """Names of pymeshlab's filters."""
    return list(pymeshlab.filter_list())


def read_script(path: str | os.PathLike) -> list[dict]:
    """Read a JSON script file (a list of steps, or {"filters": [...]})."""
    try:
        steps = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ScriptError(f"{path}: no such script file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ScriptError(f"{path}: not valid JSON ({exc})") from exc
    if isinstance(steps, dict) and "filters" in steps:
        steps = steps["filters"]
    if not isinstance(steps, list):
        raise ScriptError(f"{path}: expected a JSON list of steps like "
                          '{"filter": "tessellate", "params": {"cells": 30}}')
    return steps


def check_script(steps: list) -> list[tuple[str, dict]]:
    """Validate the shape of every step and every filter name before anything runs."""
    if not isinstance(steps, (list, tuple)):
        raise ScriptError("a script must be a list of steps")
    tessera = load_all()
    native = set(native_filters())
    out = []
    for k, step in enumerate(steps):
        where = f"step {k}"
        if not isinstance(step, dict) or not isinstance(step.get("filter"), str):
            raise ScriptError(f"{where}: expected an object with a 'filter' name, got {json.dumps(step)[:80]}")
        extra = [key for key in step if key not in _STEP_KEYS]
        if extra:
            raise ScriptError(f"{where} ({step['filter']}): unknown field {extra[0]!r}; a step has "
                              f"{', '.join(_STEP_KEYS)}")
        params = step.get("params", {})
        if params is None:
            params = {}
        if not isinstance(params, dict):
            raise ScriptError(f"{where} ({step['filter']}): 'params' must be an object, got {json.dumps(params)[:60]}")
        name = step["filter"]
        if name not in tessera and name not in native:
            near = close_matches(name, list(tessera) + sorted(native), n=4)
            hint = f"; did you mean {', '.join(near)}?" if near else ""
            raise UnknownFilterError(f"{where}: unknown filter {name!r}{hint} (Tessera filters: "
                                     f"{', '.join(tessera)}; native ones: pymeshlab.print_filter_list())")
        out.append((name, params))
    return out


def run_script(ms, steps: list, progress: Callable[[int, str, dict], None] | None = None) -> list[dict]:
    """Apply ``steps`` to ``ms`` in order. Returns [{"filter": name, "result": dict}, ...].

    progress : called after each step with (index, name, result). Errors name the step.
    """
    calls = check_script(steps)
    tessera = load_all()
    results = []
    for k, (name, params) in enumerate(calls):
        try:
            if name in tessera:
                result = tessera[name].function(ms, **params)
            else:
                result = run_native(ms, name, params)
        except FilterParameterError as exc:
            raise FilterParameterError(exc.filter, exc.parameter, f"{exc.detail} (script step {k})") from exc
        except TesseraError as exc:
            if isinstance(exc, ScriptError):
                raise
            raise type(exc)(f"step {k} ({name}): {exc}") from exc
        results.append({"filter": name, "result": result or {}})
        if progress:
            progress(k, name, result or {})
    return results


def run_native(ms, name: str, params: dict) -> dict:
    """``ms.apply_filter(name, **params)`` with JSON values converted; ScriptError on failure."""
    if name in ("load_project", "load_new_mesh", "save_current_mesh", "save_project"):
        raise ScriptError(f"{name} is not a filter; the runner loads MESH and writes -o OUT")
    if ms.mesh_number() == 0 and not name.startswith("create_"):
        raise ScriptError(f"{name}: the MeshSet holds no mesh")
    known = _native_parameters(ms, name)
    if known is not None:
        unknown = [p for p in params if p not in known]
        if unknown:
            near = close_matches(unknown[0], known)
            hint = f"; did you mean {' or '.join(near)}?" if near else ""
            raise ScriptError(f"{name}: no parameter {unknown[0]!r}{hint} (its parameters: "
                              f"{', '.join(known) or 'none'})")
    kwargs = {key: _native_value(value) for key, value in params.items()}
    try:
        result = ms.apply_filter(name, **kwargs)
    except pymeshlab.PyMeshLabException as exc:
        raise ScriptError(f"{name} failed: {' '.join(str(exc).split())}") from exc
    return _jsonable(result or {})


def _native_parameters(ms, name: str) -> list[str] | None:
    try:
        return list(ms.filter_parameter_values(name))
    except Exception:  # noqa: BLE001  (pymeshlab raises its own types; the filter call reports the rest)
        return None


def _native_value(value: Any) -> Any:
    if isinstance(value, dict) and len(value) == 1:
        (key, x), = value.items()
        if key == "percentage":
            return pymeshlab.PercentageValue(float(x))
        if key in ("absolute", "pure"):
            return pymeshlab.PureValue(float(x))
        if key == "color":
            r, g, b, *a = [int(c) for c in x]
            return pymeshlab.Color(r, g, b, a[0] if a else 255)
    if isinstance(value, list) and value and all(isinstance(x, (int, float, list)) and not isinstance(x, bool)
                                                 for x in value):
        return np.asarray(value, dtype=np.float64)
    return value


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)
