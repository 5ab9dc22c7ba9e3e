"""Progress and messages of long engine runs, shown through FreeCAD.

- :class:`GrowthProgress` is the ``progress`` callback of ``core`` (``(step, active, max_base)``,
  called every few growth steps). It drives ``FreeCAD.Base.ProgressIndicator`` when this FreeCAD
  has it (busy indicator in the GUI's status bar; a console sequencer headless) and prints a
  progress line to the Report view at most once a second after the first two seconds.
- :func:`cancel_watch` makes a long run cancellable in the GUI (``gui.cancel.EscapeCancel``,
  installed at GUI start-up: features import no GUI module). Inside ``doc.recompute()`` FreeCAD
  0.20 runs its own progress sequencer, and an indicator started by a feature's ``execute`` is
  nested in it and inert: it processes no events, so Esc never reaches it. EscapeCancel therefore
  lets Qt process events itself (at most every 0.15 s: the window repaints, the status bar shows
  the progress) with an event filter that catches Esc (installed last, so it sees the key before
  FreeCAD's own filter) and asks "Cancel ...?". A confirmed cancel becomes a
  :class:`core.errors.TesseraError`, so the feature reports it like any other error, keeps its
  last results and stays usable.
- :func:`install_console_logging` forwards the ``tessera`` logger (the engine says, e.g., when
  ``--backend auto`` falls back to numpy) to ``FreeCAD.Console``.
"""

from __future__ import annotations

import logging
import time

import FreeCAD


class _ConsoleHandler(logging.Handler):
    """``logging`` -> FreeCAD's Report view (warnings and errors; info as log messages)."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            text = "Tessera: " + " ".join(self.format(record).split()) + "\n"
            if record.levelno >= logging.ERROR:
                FreeCAD.Console.PrintError(text)
            elif record.levelno >= logging.WARNING:
                FreeCAD.Console.PrintWarning(text)
            else:
                FreeCAD.Console.PrintLog(text)
        except Exception:  # a message must never break a recompute
            pass


def install_console_logging() -> None:
    """Route the ``tessera`` logger to ``FreeCAD.Console`` (idempotent)."""
    logger = logging.getLogger("tessera")
    if any(isinstance(h, _ConsoleHandler) for h in logger.handlers):
        return
    logger.addHandler(_ConsoleHandler())
    if logger.level == logging.NOTSET:
        logger.setLevel(logging.INFO)
    logger.propagate = False  # no second copy on stderr through logging's last resort


class _NoCancel:
    """Headless: nothing to cancel from."""

    def __init__(self, label: str) -> None:
        self.label = label

    def __enter__(self) -> "_NoCancel":
        return self

    def check(self, message: str) -> None:
        pass

    def __exit__(self, *exc) -> None:
        pass


#: label -> a context manager with ``check(message)`` that raises TesseraError on a cancel:
#: set by the GUI at start-up (``freecad_workbench.gui.cancel.install``; features import no GUI).
_CANCEL_FACTORY = _NoCancel


def set_cancel_factory(factory) -> None:
    """Install the GUI's cancel watch (``None``: back to none)."""
    global _CANCEL_FACTORY
    _CANCEL_FACTORY = factory or _NoCancel


def cancel_watch(label: str):
    """A cancel watch for one long run (see the module docstring); a no-op headless."""
    return _CANCEL_FACTORY(label)


class GrowthProgress:
    """Context manager and ``core`` progress callback for one long run.

    label : what runs, e.g. ``"Tessera: growing 50 cells on Bunny"``
    """

    def __init__(self, label: str, quiet_s: float = 2.0, every_s: float = 1.0) -> None:
        self.label = label
        self.quiet_s, self.every_s = quiet_s, every_s
        self.bar = None
        self.t0 = self.last = time.perf_counter()
        self.cancel = cancel_watch(label)

    def __enter__(self) -> "GrowthProgress":
        self.t0 = self.last = time.perf_counter()
        self.cancel.__enter__()
        indicator = getattr(FreeCAD.Base, "ProgressIndicator", None)
        if indicator is not None:
            try:
                self.bar = indicator()
                self.bar.start(self.label, 0)  # 0 steps: a busy indicator
            except Exception:
                self.bar = None
        return self

    def __call__(self, step: int, active: int, max_base: float) -> None:
        if self.bar is not None:
            try:
                self.bar.next(True)
            except Exception as exc:  # Base::AbortException: the user pressed Esc / Cancel
                from core.errors import TesseraError

                raise TesseraError(f"cancelled by the user at growth step {step}") from exc
        self.cancel.check(f"growth step {step}, {active} vertices moving")
        now = time.perf_counter()
        if now - self.t0 > self.quiet_s and now - self.last > self.every_s:
            self.last = now
            FreeCAD.Console.PrintMessage(
                f"{self.label}: step {step}, {active} vertices moving, {now - self.t0:.0f} s\n")

    def __exit__(self, *exc) -> None:
        self.cancel.__exit__()
        if self.bar is not None:
            try:
                self.bar.stop()
            except Exception:
                pass
            self.bar = None
