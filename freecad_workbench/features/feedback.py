"""Progress and messages of long engine runs, shown through FreeCAD.

- :class:`GrowthProgress` is the ``progress`` callback of ``core`` (``(step, active, max_base)``,
  called every few growth steps). It drives ``FreeCAD.Base.ProgressIndicator`` when this FreeCAD
  has it (busy indicator in the GUI's status bar, where Esc cancels; a console sequencer
  headless) and prints a progress line to the Report view at most once a second after the first
  two seconds. A cancel becomes a :class:`core.errors.TesseraError`, so the feature reports it
  like any other error and stays usable.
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


class GrowthProgress:
    """Context manager and ``core`` progress callback for one long run.

    label : what runs, e.g. ``"Tessera: growing 50 cells on Bunny"``
    """

    def __init__(self, label: str, quiet_s: float = 2.0, every_s: float = 1.0) -> None:
        self.label = label
        self.quiet_s, self.every_s = quiet_s, every_s
        self.bar = None
        self.t0 = self.last = time.perf_counter()

    def __enter__(self) -> "GrowthProgress":
        self.t0 = self.last = time.perf_counter()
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
        now = time.perf_counter()
        if now - self.t0 > self.quiet_s and now - self.last > self.every_s:
            self.last = now
            FreeCAD.Console.PrintMessage(
                f"{self.label}: step {step}, {active} vertices moving, {now - self.t0:.0f} s\n")

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            try:
                self.bar.stop()
            except Exception:
                pass
            self.bar = None
