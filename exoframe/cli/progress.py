"""A minimal progress bar on stderr (no dependency; silent when stderr is not a terminal unless forced)."""

from __future__ import annotations

import sys


class ProgressBar:
    """``bar(i, n)`` redraws ``[#####.....]  42%  i/n``; ``bar.close()`` ends the line."""

    def __init__(self, label: str, width: int = 30, stream=None, force: bool = False) -> None:
        self.label, self.width = label, width
        self.stream = stream or sys.stderr
        self.enabled = force or self.stream.isatty()
        self._last = -1

    def __call__(self, i: int, n: int) -> None:
        """Show ``i`` of ``n`` done (redrawn only when the percentage changes)."""
        pct = int(100 * i / max(1, n))
        if pct == self._last:
            return
        self._last = pct
        fill = int(self.width * i / max(1, n))
        line = f"\r{self.label} [{'#' * fill}{'.' * (self.width - fill)}] {pct:3d}%  {i}/{n}"
        if self.enabled:
            self.stream.write(line)
            self.stream.flush()

    def close(self) -> None:
        """End the bar's line."""
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()
