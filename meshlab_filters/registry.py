"""The list of Tessera's MeshLab filters: names, parameters, types, defaults, descriptions.

A filter is a function ``f(ms: pymeshlab.MeshSet, *, params) -> dict`` decorated with
:func:`tessera_filter`. The decorator records a :class:`FilterSpec` in :data:`FILTERS` and wraps
the function so that every parameter is checked before any work starts: a wrong name, type or
value raises :class:`FilterParameterError` naming the filter, the parameter and what is allowed.
Defaults come from the function's signature (one source of truth); the decorator refuses a
function whose keyword parameters and declared :class:`Param` entries differ.

Adding a filter (decomposition, fabrication, ...): write the function in a module of this
package, decorate it, and add the module's name to ``FILTER_MODULES``.

This module does not import pymeshlab (so the list can be read anywhere).
"""

from __future__ import annotations

import difflib
import functools
import importlib
import inspect
import math
import os
from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np

from core.errors import ParameterError

#: modules whose import registers filters, in listing order
FILTER_MODULES = ("meshlab_filters.filters", "meshlab_filters.decompose", "meshlab_filters.fabricate",
                  "meshlab_filters.partition", "meshlab_filters.paths", "meshlab_filters.analyse",
                  "meshlab_filters.project")

_NO_DEFAULT = inspect.Parameter.empty


class FilterParameterError(ParameterError):
    """A filter parameter is missing, unknown, of the wrong type or out of range.

    filter : the filter's name; parameter : the parameter's name. A ``ValueError`` (and a
    ``core.errors.ParameterError``), so ``except ValueError`` catches it.
    """

    def __init__(self, filter_name: str, parameter: str, detail: str) -> None:
        self.filter = filter_name
        self.parameter = parameter
        self.detail = detail
        super().__init__(f"{filter_name}: parameter '{parameter}' {detail}")


@dataclass(frozen=True)
class Param:
    """One filter parameter.

    kind : 'int', 'float', 'str', 'bool', 'path', 'ops' (a list of edit objects), 'cells'
        (a list of cell ids) or 'vec3' (three finite numbers, e.g. a point in mm); optional : None
        is allowed; min/max : inclusive bounds (numbers);
    choices : allowed strings; suffix : required file suffix (paths); default : filled in from
    the function's signature.
    """

    name: str
    kind: str
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] | None = None
    optional: bool = False
    suffix: str | None = None
    default: Any = field(default=_NO_DEFAULT, compare=False)

    @property
    def type_name(self) -> str:
        base = {"int": "int", "float": "float", "str": "str", "bool": "bool", "path": "str (path)",
                "ops": "list[dict]", "cells": "list[int]", "vec3": "tuple[float, float, float]"}[self.kind]
        return f"{base} | None" if self.optional else base

    def allowed(self) -> str:
        """The allowed values, in words (used in messages and listings)."""
        if self.kind in ("int", "float"):
            what = "an integer" if self.kind == "int" else "a number"
            if self.min is not None and self.max is not None:
                text = f"{what} in [{_num(self.min)}, {_num(self.max)}]"
            elif self.min is not None:
                text = f"{what} >= {_num(self.min)}"
            elif self.max is not None:
                text = f"{what} <= {_num(self.max)}"
            else:
                text = what
        elif self.kind == "str":
            text = "one of " + ", ".join(repr(c) for c in self.choices) if self.choices else "a string"
        elif self.kind == "bool":
            text = "True or False"
        elif self.kind == "path":
            text = "a file path" + (f" ending in {self.suffix}" if self.suffix else "")
        elif self.kind == "ops":
            text = 'a list of edits like {"op": "insert", "vertex": 12} (see core.editing.editor.OPS)'
        elif self.kind == "vec3":
            text = "three finite numbers [x, y, z]"
        else:
            text = "a non-empty list of cell ids"
        return text + (" or None" if self.optional else "")

    def check(self, filter_name: str, value: Any) -> Any:
        """The value, normalised (numpy scalars to Python, paths to str); else FilterParameterError."""
        if value is None:
            if self.optional:
                return None
            self._fail(filter_name, value)
        kind = self.kind
        if kind == "int":
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                self._fail(filter_name, value)
            value = int(value)
            self._bounds(filter_name, value)
        elif kind == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                self._fail(filter_name, value)
            value = float(value)
            if not math.isfinite(value):
                self._fail(filter_name, value)
            self._bounds(filter_name, value)
        elif kind == "str":
            if not isinstance(value, str) or (self.choices and value not in self.choices):
                hint = _close(value, self.choices) if isinstance(value, str) and self.choices else ""
                self._fail(filter_name, value, hint)
        elif kind == "bool":
            if not isinstance(value, (bool, np.bool_)):
                self._fail(filter_name, value)
            value = bool(value)
        elif kind == "path":
            if not isinstance(value, (str, os.PathLike)) or not os.fspath(value):
                self._fail(filter_name, value)
            value = os.fspath(value)
            if self.suffix and not value.lower().endswith(self.suffix):
                self._fail(filter_name, value)
        elif kind == "ops":
            if isinstance(value, (str, bytes, dict)) or not isinstance(value, (list, tuple)):
                self._fail(filter_name, value)
            bad = [k for k, op in enumerate(value) if not isinstance(op, dict) or "op" not in op]
            if bad:
                raise FilterParameterError(filter_name, self.name, f"item {bad[0]} ({value[bad[0]]!r}) is not an "
                                           f"edit object with an 'op' field; expected {self.allowed()}")
            value = [dict(op) for op in value]
        elif kind == "cells":
            if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__iter__"):
                self._fail(filter_name, value)
            value = list(value)
            if not value or any(isinstance(c, bool) or not isinstance(c, (int, np.integer)) for c in value):
                self._fail(filter_name, value)
            value = [int(c) for c in value]
        elif kind == "vec3":
            value = self._vec3(filter_name, value)
        return value

    def _vec3(self, filter_name: str, value: Any) -> tuple[float, float, float]:
        if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__") or len(value) != 3:
            self._fail(filter_name, value)
        if any(isinstance(c, (bool, np.bool_)) or not isinstance(c, (int, float, np.integer, np.floating))
               or not math.isfinite(float(c)) for c in value):
            self._fail(filter_name, value)
        return tuple(float(c) for c in value)

    def _bounds(self, filter_name: str, value: float) -> None:
        if (self.min is not None and value < self.min) or (self.max is not None and value > self.max):
            self._fail(filter_name, value)

    def _fail(self, filter_name: str, value: Any, hint: str = "") -> None:
        shown = repr(value)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        raise FilterParameterError(filter_name, self.name, f"must be {self.allowed()}, got {shown}{hint}")


@dataclass(frozen=True)
class FilterSpec:
    """A registered filter. function : the checked entry point; params : in signature order."""

    name: str
    function: Callable[..., dict]
    description: str
    params: tuple[Param, ...]
    category: str = "Tessera"

    def param(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)

    def format(self) -> str:
        """The filter's entry as ``--list`` prints it (pymeshlab's print_filter_parameter_list style)."""
        lines = [f"{self.name} filter - {self.description}", "list of parameter names:"]
        for p in self.params:
            default = "(required)" if p.default is _NO_DEFAULT else f"= {p.default!r}"
            lines.append(f"\t{p.name} : {p.type_name} {default}")
            lines.append(f"\t\t{p.description}; {p.allowed()}")
        return "\n".join(lines)


#: name -> FilterSpec, in registration order
FILTERS: dict[str, FilterSpec] = {}


def tessera_filter(description: str, *params: Param, name: str | None = None, category: str = "Tessera"):
    """Register ``f(ms, ..., *, params) -> dict`` as a filter and check its arguments on every call."""

    def decorate(fn: Callable[..., dict]) -> Callable[..., dict]:
        fname = name or fn.__name__
        sig = inspect.signature(fn)
        sig_params = list(sig.parameters.values())[1:]  # the first one is the MeshSet
        declared = {p.name: p for p in params}
        names = [p.name for p in sig_params]
        if set(names) != set(declared) or len(names) != len(declared):
            raise TypeError(f"filter {fname}: signature parameters {names} differ from the declared "
                            f"{list(declared)}")
        full = tuple(replace(declared[p.name], default=p.default) for p in sig_params)
        spec_holder: list[FilterSpec] = []

        @functools.wraps(fn)
        def checked(ms, *args, **kwargs):
            spec = spec_holder[0]
            unknown = [k for k in kwargs if k not in declared]
            if unknown:
                raise FilterParameterError(fname, unknown[0], f"is not a parameter of {fname}"
                                           f"{_close(unknown[0], names) or '.'} Its parameters: {', '.join(names)}")
            try:
                bound = sig.bind(ms, *args, **kwargs)
            except TypeError as exc:
                missing = [p.name for p in sig_params if p.default is _NO_DEFAULT and p.name not in kwargs]
                if missing and len(args) < len(missing):
                    raise FilterParameterError(fname, missing[len(args)], "is required") from None
                raise TypeError(f"{fname}: {exc}") from None
            _check_meshset(fname, ms)
            for key, value in list(bound.arguments.items())[1:]:
                bound.arguments[key] = spec.param(key).check(fname, value)
            return fn(*bound.args, **bound.kwargs)

        spec = FilterSpec(fname, checked, description, full, category)
        spec_holder.append(spec)
        checked.spec = spec  # type: ignore[attr-defined]
        FILTERS[fname] = spec
        return checked

    return decorate


def _check_meshset(fname: str, ms: Any) -> None:
    cls = type(ms)
    if cls.__name__ != "MeshSet" or not cls.__module__.startswith("pymeshlab"):
        raise TypeError(f"{fname}: the first argument must be a pymeshlab.MeshSet, got {cls.__name__}")


def load_all() -> dict[str, FilterSpec]:
    """Import every filter module (registering its filters) and return :data:`FILTERS`."""
    for module in FILTER_MODULES:
        importlib.import_module(module)
    return FILTERS


def get_filter(name: str) -> FilterSpec:
    """The Tessera filter called ``name``; KeyError naming close matches otherwise."""
    filters = load_all()
    if name not in filters:
        raise KeyError(f"no Tessera filter {name!r}{_close(name, filters)}")
    return filters[name]


def format_filter_list(name: str | None = None) -> str:
    """Every filter's entry (or one filter's), as ``python -m meshlab_filters --list [NAME]``."""
    filters = load_all()
    chosen = [get_filter(name)] if name else list(filters.values())
    return "\n\n".join(spec.format() for spec in chosen)


def close_matches(name: str, candidates, n: int = 3) -> list[str]:
    """Up to ``n`` candidates that look like ``name`` (difflib), best first."""
    return difflib.get_close_matches(str(name), list(candidates), n=n, cutoff=0.6)


def _close(name: str, candidates) -> str:
    near = close_matches(name, candidates or ())
    return f"; did you mean {' or '.join(repr(c) for c in near)}?" if near else ""


def _num(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"
