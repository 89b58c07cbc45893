"""
A one-line progress bar for long runs: percent, simulated hours, samples/s and ETA.

Several runs (one per worker process) report into one bar; the bar is redrawn at most a few
times a second, on stderr, and only when stderr is a terminal or ``force`` is set.
"""

import sys
import time
from typing import TextIO


class Progress:
    """
    Aggregate progress of ``total`` samples at ``rate_hz`` over one or more runs.

    Parameters
    ----------
    total : int, samples of all runs together
    rate_hz : float, IMU sample rate (to show simulated hours)
    label : str, shown before the bar
    runs : int, number of runs sharing the bar (simulated hours shown per run)
    stream : where to draw (stderr by default)
    """

    def __init__(self, total: int, *, rate_hz: float, label: str = '', runs: int = 1,
                 stream: TextIO | None = None, min_interval_s: float = 0.25) -> None:
        self.total = max(1, total)
        self.rate_hz = rate_hz
        self.label = label
        self.runs = max(1, runs)
        self.stream = stream if stream is not None else sys.stderr
        self.min_interval_s = min_interval_s
        self._done: dict[object, int] = {}
        self._start = time.monotonic()
        self._last_draw = 0.0
        self._live = bool(getattr(self.stream, 'isatty', lambda: False)())

    def update(self, key: object, done: int) -> None:
        """Record that run ``key`` has finished ``done`` samples; redraw if due."""
        self._done[key] = done
        now = time.monotonic()
        if now - self._last_draw >= self.min_interval_s or self.done >= self.total:
            self._last_draw = now
            self.draw(final=False)

    @property
    def done(self) -> int:
        """Samples finished over all runs."""
        return sum(self._done.values())

    def line(self) -> str:
        """The current progress line."""
        done = self.done
        elapsed = max(time.monotonic() - self._start, 1e-9)
        fraction = done / self.total
        speed = done / elapsed
        eta = (self.total - done) / speed if speed > 0 else float('inf')
        width = 30
        filled = int(round(width * fraction))
        hours = done / self.runs / self.rate_hz / 3600.0
        total_hours = self.total / self.runs / self.rate_hz / 3600.0
        eta_text = f'{eta:5.0f} s' if eta != float('inf') else '    ? s'
        return (f'{self.label}[{"#" * filled}{"." * (width - filled)}] {100 * fraction:5.1f}% '
                f'{hours:6.2f}/{total_hours:.2f} h simulated  {speed / 1e6:5.2f} M samples/s  '
                f'ETA {eta_text}')

    def draw(self, *, final: bool) -> None:
        """Draw the line (in place on a terminal; as plain lines otherwise, when final)."""
        if self._live:
            self.stream.write('\r' + self.line() + ('\n' if final else ''))
            self.stream.flush()
        elif final:
            self.stream.write(self.line() + '\n')
            self.stream.flush()

    def finish(self) -> None:
        """Draw the final state."""
        self.draw(final=True)
