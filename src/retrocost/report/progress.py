"""The terminal progress bar shared by every long command (dependency-free, stderr).

``retrocost run``, ``reproduce``, ``bench`` and the Monte Carlo experiments show
their progress through one `ProgressBar`::

    ir-adaptive-noise [########------------]  4/10  runs 2/3   elapsed 12.3 s  eta 18 s

On a terminal it redraws in place (and ticks the elapsed time every half second
while nothing reports); when the stream is not a terminal (a CI log, a pipe) it
stays quiet unless asked (``enabled=True``, the CLI's ``--progress``), and then
prints a plain line at most every few seconds instead of redrawing.

Examples
--------
>>> import io
>>> from retrocost.report.progress import ProgressBar
>>> out = io.StringIO()
>>> with ProgressBar(3, label="demo", stream=out, enabled=True) as bar:
...     for i in range(3):
...         bar.advance(f"item {i}")
>>> "3/3" in out.getvalue()
True
"""

from __future__ import annotations

import shutil
import sys
import threading
import time

__all__ = ["ProgressBar", "progress_enabled"]

_TICK = 0.5          # s between redraws of the elapsed time on a terminal
_LOG_EVERY = 5.0     # s between lines on a non-terminal stream (when enabled)


def progress_enabled(stream=None, enabled: bool | None = None) -> bool:
    """Whether a bar on `stream` draws: `enabled` if given, else whether it is a terminal."""
    if enabled is not None:
        return bool(enabled)
    stream = stream if stream is not None else sys.stderr
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class ProgressBar:
    """A progress bar over `total` items with an optional inner count (e.g. Monte Carlo runs).

    Parameters
    ----------
    total : int or None
        Number of items; None for an unknown total (only the inner count and the
        elapsed time are shown).
    label : str
        Shown before the bar (e.g. the experiment's name).
    stream : file, optional
        Where to draw (default ``sys.stderr``).
    enabled : bool, optional
        Draw even when `stream` is not a terminal (True), never (False), or only on a
        terminal (None, the default).
    width : int
        Bar width in characters (shrunk to fit the terminal).

    Methods
    -------
    advance(text="")
        One item finished.
    show(text)
        Name what runs now (before it finishes).
    sub(done, total)
        Inner progress of the current item; usable as a ``progress(done, total)`` callback.
    print(message, file=None)
        Print a line (default stdout) without garbling the bar.
    close()
        Finish the bar (also on leaving a ``with`` block).
    """

    def __init__(self, total: int | None = None, *, label: str = "", stream=None,
                 enabled: bool | None = None, width: int = 24):
        self.total = None if total is None else max(int(total), 1)
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = progress_enabled(self.stream, enabled)
        try:
            self._tty = bool(self.stream.isatty())
        except (AttributeError, ValueError):
            self._tty = False
        self.width = width
        self.done = 0
        self.text = ""
        self.inner = None                      # (done, total) of the current item
        self.t0 = time.perf_counter()
        self._last_log = -_LOG_EVERY
        self._lock = threading.RLock()
        self._drawn = False
        self._closed = False
        self._finished = False
        self._stop = threading.Event()
        self._ticker = None
        self._start_ticker()

    def _start_ticker(self) -> None:
        """Tick the elapsed time on a terminal until the bar finishes (or closes)."""
        if self.enabled and self._tty and (self._ticker is None or not self._ticker.is_alive()):
            self._stop = threading.Event()
            self._ticker = threading.Thread(target=self._tick, args=(self._stop,),
                                            name="retrocost-progress", daemon=True)
            self._ticker.start()

    def _resume(self) -> None:
        """A report after the bar finished (its total grew): draw and tick again."""
        if self._finished:
            self._finished = False
            self._start_ticker()

    # -- reporting ------------------------------------------------------------------
    def show(self, text: str) -> None:
        """Name what is running now (before it finishes); resets the inner count."""
        with self._lock:
            self._resume()
            self.text, self.inner = text, None
            self._draw()

    def advance(self, text: str = "") -> None:
        """Mark one item finished."""
        with self._lock:
            self._resume()
            self.done += 1
            if self.total is not None:
                self.done = min(self.done, self.total)
            if text:
                self.text = text
            self.inner = None
            last = self.total is not None and self.done == self.total
            self._draw(force_log=last)
            if last:                       # finished: end the line, stop ticking
                self._finish()

    def sub(self, done: int, total: int) -> None:
        """Inner progress of the current item (``progress(done, total)`` callbacks)."""
        with self._lock:
            self._resume()
            self.inner = (int(done), int(total))
            self._draw()

    __call__ = sub

    def print(self, message: str, file=None) -> None:
        """Print `message` (a line, default to stdout) above the bar."""
        file = file if file is not None else sys.stdout
        with self._lock:
            self._clear()
            print(message, file=file, flush=True)
            self._draw()

    def close(self) -> None:
        """Stop ticking and leave the terminal on a fresh line."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if not self._finished:
                self._finish()
        if self._ticker is not None and self._ticker is not threading.current_thread():
            self._ticker.join(timeout=1.0)

    def _finish(self) -> None:
        self._finished = True
        self._stop.set()
        if self.enabled and self._tty and self._drawn:
            self.stream.write("\r\033[K" + self._line() + "\n")
            self.stream.flush()
            self._drawn = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    # -- drawing --------------------------------------------------------------------
    def _line(self) -> str:
        elapsed = time.perf_counter() - self.t0
        parts = [self.label] if self.label else []
        frac = None
        if self.total is not None:
            inner = 0.0
            if self.inner and self.inner[1] > 0:
                inner = min(self.inner[0] / self.inner[1], 1.0)
            frac = min((self.done + inner) / self.total, 1.0)
        elif self.inner and self.inner[1] > 0:
            frac = min(self.inner[0] / self.inner[1], 1.0)
        cols = shutil.get_terminal_size((100, 20)).columns if self._tty else 100
        width = max(8, min(self.width, cols // 4))
        if frac is not None:
            filled = int(round(width * frac))
            parts.append("[" + "#" * filled + "-" * (width - filled) + "]")
        if self.total is not None:
            parts.append(f"{self.done:>{len(str(self.total))}}/{self.total}")
        if self.text:
            parts.append(self.text)
        if self.inner:
            parts.append(f"{self.inner[0]}/{self.inner[1]}")
        parts.append(f"{elapsed:6.1f} s")
        if frac and 0.02 < frac < 1.0 and elapsed > 3.0:
            parts.append(f"eta {elapsed * (1.0 - frac) / frac:.0f} s")
        line = "  ".join(parts)
        return line if len(line) < cols else line[: max(10, cols - 2)]

    def _draw(self, force_log: bool = False) -> None:
        if not self.enabled or self._closed:
            return
        if self._tty:
            self.stream.write("\r\033[K" + self._line())
            self.stream.flush()
            self._drawn = True
            return
        now = time.perf_counter() - self.t0
        if force_log or now - self._last_log >= _LOG_EVERY:
            self._last_log = now
            self.stream.write(self._line() + "\n")
            self.stream.flush()

    def _clear(self) -> None:
        if self.enabled and self._tty and self._drawn and not self._finished:
            self.stream.write("\r\033[K")
            self.stream.flush()

    def _tick(self, stop) -> None:
        while not stop.wait(_TICK):
            with self._lock:
                if not self._closed and not self._finished:
                    self._draw()
