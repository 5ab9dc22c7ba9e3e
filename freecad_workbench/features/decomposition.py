"""The Decomposition feature: a tessellation becomes a staircase skeleton and one shell per cell.

An ``App::DocumentObjectGroupPython`` whose proxy is :class:`Decomposition`. It links to a
Tessellation object (``Tessellation``, an ``App::PropertyLink``, so FreeCAD's dependency graph
recomputes it whenever the cells change), runs ``core.decomposition.decompose.decompose`` on that
tessellation's stored state and keeps the parts as child ``Mesh::Feature`` objects in its
``Group``: ``skeleton`` (one per connected band) and ``shell_000`` ... (one per cell). Each child
carries ``PartName``, ``PartCell`` and ``PartVolume`` (the engine's volume, mm^3).

=====================  =====================================================================
Parameters             ``Border``, ``Shell``, ``Rise``, ``Inlay``, ``Clearance`` (lengths, mm),
                       ``Steps`` (integer), ``Mould`` (no steps: the mould-like variant)
Results (read-only)    ``TotalVolume``, ``ShellVolume``, ``SkeletonVolume``, ``SolidSkinVolume``,
                       ``ShellCount``, ``SkeletonCount``, ``GapBelow``, ``ShellOffset``,
                       ``Report`` (the engine's report as JSON), ``Status``, ``Seconds``
=====================  =====================================================================

``execute`` decomposes only when the tessellation's state (the content of its ``TessFile``) or a
parameter changed: it compares a hash of both with ``InputHash``. The engine's
``core.decomposition.decompose.Decomposition`` is cached on the proxy at run time only (later stages use it:
:meth:`Decomposition.core`); after reopening a document it is computed again when needed.

This module also holds what the Fabrication feature shares with it: the stage progress of long
runs (:class:`StageProgress`) and the bookkeeping of generated children (:func:`sync_children`).

Do not rename this module or the class: saved documents name them.
"""

from __future__ import annotations

import hashlib
import json
import re
import time
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import FreeCAD

from freecad_workbench.features.base import (
    HIDDEN, READ_ONLY, FeatureProxy, PropertySpec, one_line, proxy_of, rename_options, run_reporting,
)

TYPE = "Tessera::Decomposition"
GROUP = "Decomposition"
RESULT_GROUP = "Decomposition Result"

#: Version of the input hash's payload; bump it to make old documents decompose again once.
_HASH_VERSION = 1

#: Dynamic property that marks a child made by a Tessera feature (its key among the siblings).
CHILD_KEY = "TesseraKey"

#: Colours (0..1) of shells and skeleton parts in the GUI, as ``core.output.fabfiles.KIND_COLORS``.
SHELL_COLOR = (90 / 255, 150 / 255, 210 / 255)
SKELETON_COLOR = (190 / 255, 190 / 255, 196 / 255)

PROPERTIES = (
    PropertySpec("App::PropertyLink", "Tessellation", GROUP,
                 "The Tessera Tessellation whose cells are decomposed"),
    PropertySpec("App::PropertyLength", "Border", GROUP,
                 "Skeleton width between two shells at the surface", 4.0),
    PropertySpec("App::PropertyLength", "Shell", GROUP, "Shell thickness", 1.0),
    PropertySpec("App::PropertyInteger", "Steps", GROUP,
                 "Staircase steps under the top layer (0..10; 0: a flat inlay)", 2),
    PropertySpec("App::PropertyLength", "Rise", GROUP, "Thickness of each step", 1.0),
    PropertySpec("App::PropertyLength", "Inlay", GROUP,
                 "How much further each step reaches under the shell", 1.5),
    PropertySpec("App::PropertyLength", "Clearance", GROUP,
                 "Gap between a shell and the skeleton, sideways and below", 0.4),
    PropertySpec("App::PropertyBool", "Mould", GROUP,
                 "Mould-like variant: no steps; the fabrication holds the shells by snaps on their sides", False),
    PropertySpec("App::PropertyBool", "Strict", GROUP,
                 "Refuse the model where one place lacks room, instead of adapting the design there "
                 "(narrower border, merged or closed cells, thinner shell; listed in Adaptations)", False),
    PropertySpec("App::PropertyString", "Status", RESULT_GROUP,
                 "Outcome of the last recompute", "", mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyStringList", "Adaptations", RESULT_GROUP,
                 "Where the design was changed locally to fit, and why (one line each; also in Report)", [],
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "ShellCount", RESULT_GROUP, "Number of shells", 0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "SkeletonCount", RESULT_GROUP,
                 "Number of skeleton parts (one per connected band)", 0, mode=READ_ONLY,
                 output=True),
    PropertySpec("App::PropertyVolume", "TotalVolume", RESULT_GROUP,
                 "Volume of all parts", 0.0, mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyVolume", "ShellVolume", RESULT_GROUP,
                 "Volume of the shells", 0.0, mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyVolume", "SkeletonVolume", RESULT_GROUP,
                 "Volume of the skeleton", 0.0, mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyVolume", "SolidSkinVolume", RESULT_GROUP,
                 "Volume of a solid skin of the same surface and the shell's thickness",
                 0.0, mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyLength", "GapBelow", RESULT_GROUP,
                 "Smallest gap measured between a shell's bottom and the step under it", 0.0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyLength", "ShellOffset", RESULT_GROUP,
                 "Distance from the skeleton's border to the shells' edge", 0.0,
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyString", "Report", RESULT_GROUP,
                 "The engine's report (JSON): parameters, volumes, parts, gaps, timings", "",
                 mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyFloat", "Seconds", RESULT_GROUP,
                 "Time of the last decomposition, s", 0.0, mode=READ_ONLY, output=True),
    PropertySpec("App::PropertyInteger", "Runs", RESULT_GROUP,
                 "How many times the engine ran (diagnostics)", 0, mode=HIDDEN, output=True),
    PropertySpec("App::PropertyString", "InputHash", RESULT_GROUP,
                 "Hash of the tessellation state and parameters of the results", "",
                 mode=HIDDEN, output=True),
)

#: The engine's option names in messages -> this feature's property names.
_OPTION_NAMES = (("--border", "Border"), ("--shell", "Shell"), ("--steps", "Steps"),
                 ("--rise", "Rise"), ("--inlay", "Inlay"), ("--clearance", "Clearance"),
                 ("--mould", "Mould"))


def property_names(message: str, names: Sequence[Tuple[str, str]] = _OPTION_NAMES) -> str:
    """``message`` with the engine's option names (``--border``) replaced by property names."""
    return rename_options(message, names)


def mm(value) -> float:
    """A length property (``Base.Quantity``) or number as a float in mm."""
    return float(getattr(value, "Value", value))


# --------------------------------------------------------------------------- shared helpers


class StageProgress:
    """Context manager and ``core`` stage-progress callback ``(fraction, message)``.

    Drives ``FreeCAD.Base.ProgressIndicator`` when this FreeCAD has it (a busy indicator in the
    GUI's status bar; a console sequencer headless), logs every stage, prints stage lines to the
    Report view once the run has taken ``quiet_s`` seconds, and in the GUI lets Esc cancel
    (``feedback.cancel_watch``). A cancel becomes a :class:`core.errors.TesseraError`.
    """

    def __init__(self, label: str, quiet_s: float = 2.0) -> None:
        from freecad_workbench.features.feedback import cancel_watch

        self.label, self.quiet_s = label, quiet_s
        self.bar = None
        self.t0 = time.perf_counter()
        self.cancel = cancel_watch(label)

    def __enter__(self) -> "StageProgress":
        self.t0 = time.perf_counter()
        self.cancel.__enter__()
        indicator = getattr(FreeCAD.Base, "ProgressIndicator", None)
        if indicator is not None:
            try:
                self.bar = indicator()
                self.bar.start(self.label, 0)
            except Exception:
                self.bar = None
        return self

    def __call__(self, fraction: float, message: str) -> None:
        if self.bar is not None:
            try:
                self.bar.next(True)
            except Exception as exc:  # Base::AbortException: the user pressed Esc / Cancel
                from core.errors import TesseraError

                raise TesseraError(f"cancelled by the user while {message}") from exc
        self.cancel.check(message)
        elapsed = time.perf_counter() - self.t0
        line = f"{self.label}: {100 * float(fraction):3.0f}% {message}, {elapsed:.0f} s\n"
        if elapsed >= self.quiet_s:
            FreeCAD.Console.PrintMessage(line)
        else:
            FreeCAD.Console.PrintLog(line)

    def __exit__(self, *exc) -> None:
        self.cancel.__exit__()
        if self.bar is not None:
            try:
                self.bar.stop()
            except Exception:
                pass
            self.bar = None


def safe_name(text: str) -> str:
    """``text`` as a FreeCAD internal object name (letters, digits, underscores)."""
    name = re.sub(r"[^A-Za-z0-9_]", "_", str(text))
    return name if name and not name[0].isdigit() else "_" + name


def _add_string(obj, name: str, value: str, doc: str = "") -> None:
    if name not in obj.PropertiesList:
        obj.addProperty("App::PropertyString", name, "Tessera", doc)
        obj.setEditorMode(name, READ_ONLY)
    if getattr(obj, name) != value:
        setattr(obj, name, value)


def set_info(obj, **values) -> None:
    """Set (adding them first) read-only dynamic properties of a generated child, group
    *Tessera*: strings, integers, floats and lists of floats by the value's type."""
    types = {str: "App::PropertyString", int: "App::PropertyInteger",
             float: "App::PropertyFloat", bool: "App::PropertyBool"}
    for name, value in values.items():
        kind = "App::PropertyFloatList" if isinstance(value, (list, tuple)) else types[type(value)]
        if name not in obj.PropertiesList:
            obj.addProperty(kind, name, "Tessera", "")
            obj.setEditorMode(name, READ_ONLY)
        setattr(obj, name, list(value) if isinstance(value, (list, tuple)) else value)


def child_key(obj) -> Optional[str]:
    """The key of a child made by a Tessera feature, or ``None`` for any other object."""
    return getattr(obj, CHILD_KEY, None) if CHILD_KEY in obj.PropertiesList else None


#: (document, object) names removed by :func:`remove_tree` in this session. FreeCAD defers the
#: removal of an object that is part of a running recompute and keeps it pending *by name*: a
#: new object given the same name later is removed at the end of a recompute too. So a name
#: removed once is never given again (:func:`fresh_name`).
_REMOVED_NAMES: set = set()


def fresh_name(doc, base: str) -> str:
    """``base`` as an object name, with a suffix if ``doc`` has such an object or had one."""
    name, k = base, 1
    while doc.getObject(name) is not None or (doc.Name, name) in _REMOVED_NAMES:
        k += 1
        name = f"{base}_{k}"
    return name


def remove_tree(obj) -> None:
    """Remove ``obj`` from its document, with the children of a generated group."""
    doc = obj.Document
    remove_generated(obj)
    _REMOVED_NAMES.add((doc.Name, obj.Name))
    try:
        doc.removeObject(obj.Name)
    except Exception as exc:  # a FreeCAD that refuses removal during a recompute
        FreeCAD.Console.PrintWarning(f"Tessera: could not remove {obj.Label} ({exc}); "
                                     "delete it by hand\n")


def remove_generated(obj) -> None:
    """Remove everything ``obj`` generated (its children with a ``TesseraKey``, recursively),
    not ``obj`` itself; children the user added stay in the document."""
    for child in reversed(list(getattr(obj, "Group", []) or [])):  # builds' links before parts
        if child_key(child) is not None:
            remove_tree(child)


#: One generated child: (key, FreeCAD type, label, fill(child) -> None).
ChildSpec = Tuple[str, str, str, Callable]


def sync_children(group, specs: Sequence[ChildSpec], name_prefix: str,
                  new_visible: bool = True) -> List:
    """Make ``group``'s generated children match ``specs``, in order; return them.

    A child is found by its ``TesseraKey`` (and type) and updated in place (its Label kept if the
    user renamed it), created when missing, and removed (with its own generated children) when
    no longer wanted. Children the user added to the group stay. Each child is filled by its
    spec's function and then marked up to date (it belongs to this recompute). New children
    are shown when ``new_visible`` (existing ones keep what the user chose).
    """
    doc = group.Document
    existing: Dict[str, object] = {}
    others = []
    for child in list(group.Group):
        key = child_key(child)
        if key is None:
            others.append(child)
        elif key in existing:  # a stray duplicate
            remove_tree(child)
        else:
            existing[key] = child
    wanted = {spec[0] for spec in specs}
    for key, child in list(existing.items()):
        kind = next((s[1] for s in specs if s[0] == key), None)
        if key not in wanted or child.TypeId != kind:
            del existing[key]
            group.Group = [c for c in group.Group if c.Name != child.Name]
            remove_tree(child)
    out = []
    for key, kind, label, fill in specs:
        child = existing.get(key)
        if child is None:
            child = doc.addObject(kind, fresh_name(doc, safe_name(f"{name_prefix}_{key}")))
            child.Label = label
            _add_string(child, CHILD_KEY, key, "Key of this generated part (do not edit)")
            child.setEditorMode(CHILD_KEY, HIDDEN)
            child.Visibility = bool(new_visible)
        fill(child)
        child.purgeTouched()
        out.append(child)
    names = [c.Name for c in out]
    if [c.Name for c in group.Group] != names + [c.Name for c in others]:
        group.Group = out + others
    return out


def set_color(obj, rgb, visible: Optional[bool] = None) -> None:
    """Colour (and visibility) of a generated child; the colour only when the GUI is up."""
    if visible is not None and obj.Visibility != visible:
        obj.Visibility = visible
    if FreeCAD.GuiUp and getattr(obj, "ViewObject", None) is not None:
        try:
            obj.ViewObject.ShapeColor = tuple(rgb)
        except Exception:
            pass


def mesh_fill(part, **info) -> Callable:
    """A fill function for :func:`sync_children`: the part's mesh and its info properties."""
    def fill(child) -> None:
        from freecad_workbench.features.meshconv import freecad_mesh

        child.Mesh = freecad_mesh(part.vertices, part.faces)
        set_info(child, PartName=str(part.name), PartCell=int(part.cell),
                 PartVolume=float(part.volume), **info)

    return fill


def file_digest(path: str) -> str:
    with open(path, "rb") as fh:
        return hashlib.sha256(fh.read()).hexdigest()


# --------------------------------------------------------------------------- the feature


def decompose_params(obj):
    """The ``core.decomposition.parts.DecomposeParams`` of a Decomposition object (raises ParameterError)."""
    from core.decomposition.parts import DecomposeParams

    return DecomposeParams(border=mm(obj.Border), shell=mm(obj.Shell), steps=int(obj.Steps),
                           rise=mm(obj.Rise), inlay=mm(obj.Inlay),
                           clearance=mm(obj.Clearance), mould=bool(obj.Mould))


def upstream(obj):
    """The Tessellation object a Decomposition links to (raises TesseraError if none)."""
    from core.errors import TesseraError

    from freecad_workbench.features.tessellation import is_tessellation

    tess = obj.Tessellation
    if tess is None:
        raise TesseraError("no tessellation: set Tessellation to a Tessera Tessellation object")
    if not is_tessellation(tess):
        raise TesseraError(f"{tess.Label!r} is not a Tessera Tessellation")
    if not tess.Proxy.has_state(tess):
        raise TesseraError(f"{tess.Label} has no cells yet ({tess.Status or 'not computed'}); "
                           "recompute it first")
    return tess


def input_hash(obj) -> str:
    """Hash of everything the parts depend on: the tessellation's stored state (edits
    included), its backend, and the parameters."""
    from dataclasses import asdict

    tess = upstream(obj)
    payload = {"v": _HASH_VERSION, "tess": file_digest(tess.TessFile),
               "backend": str(tess.Backend), "params": asdict(decompose_params(obj)),
               "strict": bool(getattr(obj, "Strict", False))}
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


class CachedStage(FeatureProxy):
    """A pipeline stage (decomposition, fabrication): its parameters and results are properties
    and children, the engine's result a run-time cache keyed by a hash of the inputs. A
    recompute whose inputs are unchanged (and whose children are there) does not run the engine.

    Subclasses give ``input_key(obj, current)`` (current: the upstream's present inputs, not
    just its published ones), ``children_present``, ``compute`` and ``status_text``, and
    ``TOGGLE``: the property whose value switches others' editor modes (``onChanged``)."""

    TOGGLE = ""

    def cached(self, key: str):
        cache = getattr(self, "_core", None)
        return cache[1] if cache is not None and cache[0] == key else None

    def drop_cache(self) -> None:
        self._core = None

    def core(self, obj):
        """The engine's result for the current inputs: cached, or computed now (and published
        into the object when its stored results are stale). Raises TesseraError."""
        key = self.input_key(obj, current=True)
        result = self.cached(key)
        if result is None:
            result = self.compute(obj, key, publish_results=key != obj.InputHash)
        return result

    def onDocumentRestored(self, obj) -> None:
        super().onDocumentRestored(obj)
        self.drop_cache()
        self.onChanged(obj, self.TOGGLE)

    def execute(self, obj) -> None:
        run_reporting(obj, self._execute, self.rename)

    @staticmethod
    def rename(message: str) -> str:
        return property_names(message)

    def _execute(self, obj) -> None:
        key = self.input_key(obj, current=False)
        if key == obj.InputHash and self.children_present(obj):
            if not obj.Status.startswith("ok"):
                obj.Status = self.status_text(obj) + " (unchanged)"
            return
        self.compute(obj, key, publish_results=True)


class Decomposition(CachedStage):
    """Proxy of a Tessera decomposition (``App::DocumentObjectGroupPython``). State: properties
    and child objects only; the engine's result is a run-time cache (:meth:`core`)."""

    Type = TYPE
    PROPERTIES = PROPERTIES
    TOGGLE = "Mould"

    def __init__(self, obj) -> None:
        super().__init__(obj)
        self.onChanged(obj, "Mould")

    def input_key(self, obj, current: bool) -> str:
        return input_hash(obj)

    def status_text(self, obj) -> str:
        return ok_status(obj)

    def onChanged(self, obj, prop: str) -> None:
        if prop == "Mould" and "Steps" in obj.PropertiesList:
            for name in ("Steps", "Inlay"):
                obj.setEditorMode(name, READ_ONLY if obj.Mould else 0)

    def children_present(self, obj) -> bool:
        keys = {child_key(c) for c in obj.Group}
        return len(keys - {None, PROFILE_KEY}) == obj.ShellCount + obj.SkeletonCount > 0

    def compute(self, obj, key: str, publish_results: bool):
        from core.decomposition.decompose import decompose

        from freecad_workbench.features.feedback import install_console_logging
        from freecad_workbench.features.tessellation import get_backend

        install_console_logging()
        params = decompose_params(obj)
        tess_obj = upstream(obj)
        tess = tess_obj.Proxy.editor(tess_obj).to_tessellation()
        t0 = time.perf_counter()
        with StageProgress(f"Tessera: decomposing {tess_obj.Label}") as progress:
            dec = decompose(tess, params, get_backend(str(tess_obj.Backend)), progress=progress,
                            strict=bool(getattr(obj, "Strict", False)))
        obj.Runs = obj.Runs + 1
        self._core = (key, dec)
        if publish_results:
            publish(obj, dec, time.perf_counter() - t0)
            obj.InputHash = key
            FreeCAD.Console.PrintMessage(f"Tessera: {obj.Label}: {obj.Status}\n")
        return dec


def ok_status(obj) -> str:
    return (f"ok: {obj.ShellCount} shells and {obj.SkeletonCount} skeleton "
            f"part{'s' * (obj.SkeletonCount != 1)}, {mm(obj.TotalVolume) / 1000:.1f} cm^3 "
            f"(a solid skin: {mm(obj.SolidSkinVolume) / 1000:.1f} cm^3)")


def publish(obj, dec, seconds: float) -> None:
    """Write a decomposition's parts (children) and results (properties) into ``obj``."""
    report = dec.report()
    specs = []
    for part in dec.skeleton:
        specs.append((part.name, "Mesh::Feature", part.name,
                      _colored(mesh_fill(part, PartKind="skeleton"), SKELETON_COLOR)))
    colours = _shell_colours(obj, dec)
    for part in dec.shells:
        specs.append((part.name, "Mesh::Feature", part.name,
                      _colored(mesh_fill(part, PartKind="shell"), colours.get(part.name, SHELL_COLOR))))
    # a fabrication made from these parts shows its own: new parts stay hidden then
    downstream = any(getattr(getattr(o, "Proxy", None), "Type", "") == "Tessera::Fabrication"
                     for o in obj.InList)
    specs.append(_profile_spec(obj, dec))
    sync_children(obj, specs, obj.Name, new_visible=not downstream)
    volumes = report["volumes_mm3"]
    obj.ShellCount = len(dec.shells)
    obj.SkeletonCount = len(dec.skeleton)
    obj.TotalVolume = float(volumes["total"])
    obj.ShellVolume = float(volumes["shells"])
    obj.SkeletonVolume = float(volumes["skeleton"])
    obj.SolidSkinVolume = float(volumes["solid_skin"])
    obj.GapBelow = max(0.0, float(report["gap_below_mm"]))
    obj.ShellOffset = max(0.0, float(report["shell_offset_mm"]))
    obj.Report = json.dumps(report, default=float)
    obj.Seconds = float(seconds)
    obj.Status = ok_status(obj) + f", in {seconds:.1f} s"
    obj.Adaptations = [f"{a.change} ({a.why})" for a in dec.adaptations]
    if dec.adaptations:   # listed one by one in Report's "adaptations"
        from core.decomposition.adapt import summary_line

        line = summary_line(dec.adaptations, len(dec.source_cells or dec.shells))
        obj.Status += "; " + line.split(";")[0]
        FreeCAD.Console.PrintWarning(f"Tessera: {obj.Label}: {line.replace('report.json', 'its Report')}\n")
    if dec.folds:   # the skeleton crosses itself there (listed in Report's "skeleton_folds")
        x, y, z = dec.folds[0]["where_mm"]
        obj.Status += f"; the skeleton folds over itself in {len(dec.folds)} cell(s)"
        FreeCAD.Console.PrintWarning(
            f"Tessera: {obj.Label}: the skeleton folds over itself in {len(dec.folds)} cell(s), most at "
            f"({x:.1f}, {y:.1f}, {z:.1f}) mm: the surface bends there more sharply than the steps are deep "
            "(fewer Steps, a smaller Rise or a larger model; see Report)\n")
    gap = float(report["gap_below_mm"])
    if gap < dec.params.clearance - 0.01:
        FreeCAD.Console.PrintWarning(
            f"Tessera: {obj.Label}: the gap under some shells is {gap:.2f} mm, not "
            f"{dec.params.clearance:g} mm: the surface turns there more sharply than the inlay "
            "can follow (see Report)\n")


def _shell_colours(obj, dec) -> dict:
    """Each shell's colour: its cell's in the Tessellation (``tessellation.cell_palette``), so a
    user matches a shell to its cell; SHELL_COLOR where the cell is not known."""
    from freecad_workbench.features.tessellation import cell_palette

    tess_obj = getattr(obj, "Tessellation", None)
    ids = list(getattr(tess_obj, "CellIds", []) or [])
    if not ids:
        return {}
    flat = list(getattr(tess_obj, "Adjacency", []) or [])
    palette = cell_palette(ids, [flat[i:i + 2] for i in range(0, len(flat) - 1, 2)])
    out = {}
    for part in dec.shells:
        cell = dec.source_cell(int(part.cell))
        if 0 <= cell < len(palette):
            out[part.name] = tuple(float(x) for x in palette[cell])
    return out


PROFILE_KEY = "inlay_profile"
#: The profile group's label: what it is, for a user who finds it in the tree.
PROFILE_LABEL = "StepProfile"


def _profile_spec(obj, dec) -> ChildSpec:
    """The ``StepProfile`` group: the staircase's section across a border, extruded and made by
    cadquery (``features.profile``), standing beside the model with its surface line at the
    model's top and the depth downwards; hidden when made (Space shows it)."""
    from freecad_workbench.features.profile import EXTRUSION, SHELL_SHOWN, profile_breps

    params = dec.params
    lo, hi = dec.layout.vertices.min(axis=0), dec.layout.vertices.max(axis=0)
    width = params.border / 2 + params.reach + SHELL_SHOWN
    # section x -> world x, section y (up) -> world z, extrusion -> world -y
    place = FreeCAD.Placement(FreeCAD.Vector(float(lo[0]) - 10.0 - width, float(lo[1]) - 10.0 + EXTRUSION,
                                             float(hi[2])), FreeCAD.Rotation(FreeCAD.Vector(1, 0, 0), 90))
    solids = []
    for name, text in profile_breps(params).items():
        rgb = SKELETON_COLOR if name == "skeleton" else SHELL_COLOR
        solids.append((f"profile_{name}", "Part::Feature", f"profile_{name}", _placed_shape(text, place, rgb)))

    def fill(group) -> None:
        sync_children(group, solids, f"{obj.Name}_profile", new_visible=False)   # shown on demand

    return (PROFILE_KEY, "App::DocumentObjectGroup", PROFILE_LABEL, fill)


def _placed_shape(text: str, placement, rgb) -> Callable:
    def fill(child) -> None:
        import Part

        shape = Part.Shape()
        shape.importBrepFromString(text)
        shape.Placement = placement
        child.Shape = shape
        set_color(child, rgb)

    return fill


def _colored(fill: Callable, rgb) -> Callable:
    def run(child) -> None:
        fill(child)
        set_color(child, rgb)

    return run


def is_decomposition(obj) -> bool:
    return proxy_of(obj, TYPE) is not None


__all__ = ["TYPE", "Decomposition", "PROPERTIES", "StageProgress", "sync_children",
           "decompose_params", "input_hash", "upstream", "is_decomposition", "property_names",
           "run_reporting", "one_line"]
