"""Progress of long work: a tqdm bar on a terminal, a plain line at least every
`LOG_INTERVAL_S` seconds elsewhere (logs, pipes, CI, schedulers).

Off a terminal a redrawn bar is no use: its carriage returns pile up in a log file, and
tqdm draws only when the work calls `update`, so a command whose steps are long (an
evaluation job, a PPO update) can stay silent for minutes. `progress_bar` gives, there, a
tqdm that writes whole lines (done / total, rate, ETA and the postfix) no more often than
every `LOG_INTERVAL_S` seconds, and a heartbeat thread that writes one when the work has
not in that time.
"""

from __future__ import annotations

import sys
import threading
import time

from tqdm import tqdm

__all__ = ["LOG_INTERVAL_S", "progress_bar"]

LOG_INTERVAL_S = 20.0  # at most this long between two lines off a terminal (issue 24: 30 s)
LOG_FORMAT = (
    "{desc}: {n_fmt}/{total_fmt} {unit} ({percentage:.0f}%), {rate_fmt}, ETA {remaining}{postfix}"  # noqa: E501
)


class _Lines:
    """A text stream that turns tqdm's redraws (carriage return, padding) into lines."""

    def __init__(self, stream) -> None:
        self.stream = stream

    def write(self, text: str) -> None:
        line = text.replace("\r", "").rstrip()
        if line:
            self.stream.write(line + "\n")

    def flush(self) -> None:
        self.stream.flush()


class _LogProgress(tqdm):
    """tqdm writing a line at most every `mininterval` seconds, and at least as often while
    open (its heartbeat thread); `refresh()` from the work is rate-limited the same way."""

    _printed: float | None = None  # when the last line was written (None: none yet)

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)  # writes the first line: the work has started
        self._stop = threading.Event()
        self._beat = threading.Thread(target=self._heartbeat, daemon=True,
                                      name="auv3d-progress")  # fmt: skip
        self._beat.start()

    def _heartbeat(self) -> None:
        while not self._stop.wait(max(self.mininterval / 4, 0.05)):
            if self._printed is None or time.monotonic() - self._printed >= self.mininterval:
                self.refresh()

    def refresh(self, nolock: bool = False, lock_args=None) -> bool:
        if self._printed is not None and time.monotonic() - self._printed < self.mininterval:
            return False
        self._printed = time.monotonic()
        return super().refresh(nolock=nolock, lock_args=lock_args)

    def close(self) -> None:
        stop = getattr(self, "_stop", None)
        if stop is not None:
            stop.set()
            if self._beat is not threading.current_thread():
                self._beat.join(timeout=1.0)
        super().close()  # the last line, as it ended


def progress_bar(iterable=None, *, total: int | None = None, desc: str = "", unit: str = "it",
                 enabled: bool = True, initial: int = 0, stream=None) -> tqdm:  # fmt: skip
    """A tqdm over `iterable` (or `total` units): a bar when `stream` (default stderr) is a
    terminal, else lines at most `LOG_INTERVAL_S` apart; nothing with `enabled=False`."""
    stream = sys.stderr if stream is None else stream
    if not enabled:
        return tqdm(iterable, total=total, initial=initial, disable=True)
    if getattr(stream, "isatty", lambda: False)():
        return tqdm(iterable, total=total, desc=desc, unit=unit, initial=initial,
                    dynamic_ncols=True, mininterval=1.0, file=stream)  # fmt: skip
    return _LogProgress(iterable, total=total, desc=desc, unit=unit, initial=initial,
                        file=_Lines(stream), mininterval=LOG_INTERVAL_S,
                        maxinterval=LOG_INTERVAL_S, bar_format=LOG_FORMAT,
                        ascii=True)  # fmt: skip
