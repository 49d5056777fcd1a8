"""Progress bars for long work: tqdm's, on stderr, drawn only on a terminal."""

from __future__ import annotations

import sys

from tqdm import tqdm


class Progress(tqdm):
    """``with Progress(total, "label") as bar: bar.update(1)`` or ``bar.update_to(count)``."""

    def __init__(self, total: int, label: str, **options):
        options.setdefault("file", sys.stderr)
        options.setdefault("disable", None)          # None: off when the stream is not a terminal
        super().__init__(total=max(int(total), 1), desc=label, **options)

    def update_to(self, count: int) -> None:
        """Move the bar to ``count`` done (clipped to the total)."""
        self.update(min(int(count), self.total) - self.n)
