"""Shared pieces of the benchmarks: replacing one section of BENCHMARKS.md atomically."""

from __future__ import annotations

from pathlib import Path

from core.atomic import write_text

ROOT = Path(__file__).resolve().parents[1]
BENCHMARKS = ROOT / "BENCHMARKS.md"
HEADER = ("# Benchmarks\n\nRun on demand (`python -m bench.<name> --write`); each section states its "
          "command, date and machine.\n")


def replace_section(heading: str, text: str, path: Path = BENCHMARKS) -> None:
    """Replace the section starting at ``heading`` (a '## ' line) with ``text``, or append it."""
    old = path.read_text() if path.exists() else HEADER
    start = old.find(heading)
    if start < 0:
        new = old.rstrip("\n") + "\n\n" + text
    else:
        nxt = old.find("\n## ", start + len(heading))
        tail = "" if nxt < 0 else old[nxt + 1:]
        new = old[:start] + text + ("\n" + tail if tail else "")
    write_text(path, new)
