"""Progress and messages of long engine runs, shown through FreeCAD.

- :class:`GrowthProgress` is the ``progress`` callback of ``core`` (``(step, active, max_base)``,
  called every few growth steps). It drives ``FreeCAD.Base.ProgressIndicator`` when this FreeCAD
  has it (busy indicator in the GUI's status bar; a console sequencer headless) and prints a
  progress line to the Report view at most once a second after the first two seconds.
- :class:`GuiCancel` makes a long run cancellable in the GUI. Inside ``doc.recompute()`` FreeCAD
  0.20 runs its own progress sequencer, and an indicator started by a feature's ``execute`` is
  nested in it and inert: it processes no events, so Esc never reaches it. GuiCancel therefore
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


class GuiCancel:
    """Esc cancels: call :meth:`check` often (it returns at once between polls); raises
    TesseraError("cancelled by the user ...") when the user pressed Esc and confirmed. Does
    nothing without the GUI. Use as a context manager around the run."""

    POLL_S = 0.15

    def __init__(self, label: str) -> None:
        self.label = label
        self.pressed = False
        self.filter = None
        self.last = 0.0

    def __enter__(self) -> "GuiCancel":
        if not FreeCAD.GuiUp:
            return self
        try:
            from PySide import QtCore, QtGui

            watch = self

            class EscapeFilter(QtCore.QObject):
                def eventFilter(self, obj, event):  # noqa: N802 - Qt's name
                    if event.type() == QtCore.QEvent.KeyPress and event.key() == QtCore.Qt.Key_Escape:
                        watch.pressed = True
                        return True
                    return False

            self.filter = EscapeFilter()
            QtGui.QApplication.instance().installEventFilter(self.filter)
        except Exception:
            self.filter = None
        return self

    def check(self, message: str) -> None:
        """Let the GUI breathe; raise TesseraError when the user cancelled."""
        if self.filter is None:
            return
        now = time.perf_counter()
        if now - self.last < self.POLL_S:
            return
        self.last = now
        from PySide import QtGui

        try:
            import FreeCADGui

            FreeCADGui.getMainWindow().statusBar().showMessage(f"{self.label}: {message} (Esc cancels)")
        except Exception:
            pass
        QtGui.QApplication.processEvents()
        if not self.pressed:
            return
        self.pressed = False
        answer = QtGui.QMessageBox.question(None, "Tessera", f"Cancel {self.label.replace('Tessera: ', '')}?",
                                            QtGui.QMessageBox.Yes | QtGui.QMessageBox.No, QtGui.QMessageBox.No)
        if answer == QtGui.QMessageBox.Yes:
            from core.errors import TesseraError

            raise TesseraError(f"cancelled by the user while {message}")

    def __exit__(self, *exc) -> None:
        if self.filter is not None:
            try:
                from PySide import QtGui

                QtGui.QApplication.instance().removeEventFilter(self.filter)
                import FreeCADGui

                FreeCADGui.getMainWindow().statusBar().clearMessage()
            except Exception:
                pass
            self.filter = None


class GrowthProgress:
    """Context manager and ``core`` progress callback for one long run.

    label : what runs, e.g. ``"Tessera: growing 50 cells on Bunny"``
    """

    def __init__(self, label: str, quiet_s: float = 2.0, every_s: float = 1.0) -> None:
        self.label = label
        self.quiet_s, self.every_s = quiet_s, every_s
        self.bar = None
        self.t0 = self.last = time.perf_counter()
        self.cancel = GuiCancel(label)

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
