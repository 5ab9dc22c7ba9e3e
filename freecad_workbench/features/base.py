"""What every Tessera feature proxy shares: property specs, (no) proxy state, error reporting.

FreeCAD keeps a FeaturePython object's state in its properties; the Python proxy is recreated
from its module and class name when a document is opened. So a proxy here

- declares its properties as :class:`PropertySpec` rows and adds the missing ones both when it
  is created and in ``onDocumentRestored`` (documents written by an older Tessera gain the new
  properties without losing anything);
- keeps nothing worth saving on itself: ``dumps``/``loads`` (FreeCAD 1.x) and
  ``__getstate__``/``__setstate__`` (FreeCAD 0.20) save and restore ``None``. A proxy may hold a
  *cache* (rebuilt from properties on demand), never state.

Imports only FreeCAD (no numpy, no core) so that it stays cheap.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Optional, Sequence

import FreeCAD

#: ``addProperty`` attribute bits (App::PropertyType).
PROP_OUTPUT = 8  # changing it does not touch the object (results written by execute)

#: ``setEditorMode`` values.
EDITABLE, READ_ONLY, HIDDEN = 0, 1, 2


@dataclass(frozen=True)
class PropertySpec:
    """One property of a feature.

    type : FreeCAD property type, e.g. ``"App::PropertyInteger"``
    name, group, doc : as shown in the property editor
    default : assigned when the property is added (``None``: the type's own default)
    choices : for ``App::PropertyEnumeration``, the allowed values (the first is the default)
    mode : :data:`EDITABLE`, :data:`READ_ONLY` or :data:`HIDDEN` in the property editor
    output : a result: written by the feature, changing it does not mark the object for
        recompute (``App::Prop_Output``)
    """

    type: str
    name: str
    group: str
    doc: str
    default: Any = None
    choices: Sequence[str] = ()
    mode: int = EDITABLE
    output: bool = False


def ensure_properties(obj, specs: Iterable[PropertySpec]) -> list:
    """Add the properties of ``specs`` that ``obj`` lacks; return the names added.

    Existing properties keep their values; their editor mode is set again (a newer Tessera may
    have made one read-only or hidden).
    """
    added = []
    existing = set(obj.PropertiesList)
    for spec in specs:
        if spec.name not in existing:
            obj.addProperty(spec.type, spec.name, spec.group, spec.doc,
                            PROP_OUTPUT if spec.output else 0)
            if spec.choices:
                setattr(obj, spec.name, list(spec.choices))
                setattr(obj, spec.name, spec.choices[0] if spec.default is None else spec.default)
            elif spec.default is not None:
                setattr(obj, spec.name, spec.default)
            added.append(spec.name)
        obj.setEditorMode(spec.name, spec.mode)
    return added


def one_line(text: str, limit: int = 400) -> str:
    """``text`` as one line (newlines folded), at most ``limit`` characters."""
    flat = " ".join(str(text).split())
    return flat if len(flat) <= limit else flat[: limit - 3] + "..."


def report_error(obj, message: str, status_property: str = "Status") -> str:
    """Put ``error: message`` in the object's status and one line in the Report view."""
    line = one_line(message)
    if status_property in obj.PropertiesList:
        setattr(obj, status_property, "error: " + line)
    FreeCAD.Console.PrintError(f"Tessera: {obj.Label}: {line}\n")
    return line


def rename_options(message: str, names: Sequence[tuple[str, str]]) -> str:
    """``message`` with the engine's option names (``--border``) replaced by property names."""
    import re

    for option, prop in names:
        message = re.sub(re.escape(option) + r"(?![\w-])", prop, message)
    return message


def run_reporting(obj, work, rename) -> None:
    """Run ``work(obj)`` as a feature's execute: engine errors (TesseraError, ``rename``d to the
    property names) and missing packages become ``error: ...`` in ``Status`` and one line in
    the Report view; the last results stay."""
    try:
        work(obj)
    except ImportError as exc:
        report_error(obj, f"a Python package Tessera needs is missing ({exc}); install Tessera's "
                          "packages (numpy, scipy, trimesh, manifold3d, pyamg, cadquery) into the "
                          "Python FreeCAD uses, or set TESSERA_VENV (see docs/freecad.md)")
    except Exception as exc:
        from core.errors import TesseraError

        if not isinstance(exc, TesseraError):
            raise
        report_error(obj, rename(str(exc)))


class Stateless:
    """A proxy that keeps no state of its own (it all lives in properties): FreeCAD 0.20 calls
    __getstate__/__setstate__ on save and load, 1.x dumps/loads."""

    def __getstate__(self) -> None:
        return None

    def __setstate__(self, state) -> None:
        return None

    def dumps(self) -> None:
        return None

    def loads(self, state) -> None:
        return None


class FeatureProxy(Stateless):
    """Base of Tessera's FeaturePython proxies.

    Subclasses set :attr:`Type` and :attr:`PROPERTIES` and implement ``execute``. ``__init__``
    attaches the proxy to ``obj`` and adds the properties.
    """

    #: Identifies the kind of feature (``api`` checks it); a class constant, not state.
    Type = "Tessera::Feature"
    #: The feature's properties, in the order the property editor shows them.
    PROPERTIES: Sequence[PropertySpec] = ()

    def __init__(self, obj) -> None:
        obj.Proxy = self
        ensure_properties(obj, self.PROPERTIES)

    # -- FreeCAD hooks ----------------------------------------------------------------------
    def onDocumentRestored(self, obj) -> None:
        ensure_properties(obj, self.PROPERTIES)

    def onChanged(self, obj, prop: str) -> None:  # noqa: D401 - FreeCAD hook
        pass



def proxy_of(obj, type_name: Optional[str] = None):
    """The Tessera proxy of ``obj`` (of kind ``type_name`` if given), or ``None``."""
    proxy = getattr(obj, "Proxy", None)
    if not isinstance(proxy, FeatureProxy):
        return None
    if type_name is not None and proxy.Type != type_name:
        return None
    return proxy
