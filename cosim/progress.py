"""Progress for long work: a tqdm bar on a terminal, a few plain lines in a log.

:func:`progress` returns an object with tqdm's ``update``/``set_description``/``set_postfix_str``/``close``
(and iteration when built from an iterable). When ``file`` (default stderr) is a terminal it is a tqdm bar;
otherwise (a log file, a pipe, CI) no carriage returns are written: one line at every tenth of the total
(``desc: 30/100 (30 %)``) and one at the end.
"""

from __future__ import annotations

import sys


class LineProgress:
    """tqdm's interface, printing one line per ~10 % of ``total`` (no carriage returns)."""

    def __init__(self, iterable=None, total=None, desc="", unit="it", initial=0, file=None, **_ignored):
        self.iterable = iterable
        self.total = total if total is not None else (len(iterable) if hasattr(iterable, "__len__") else None)
        self.desc, self.unit, self.n, self.file = desc, unit, int(initial), file or sys.stderr
        self.postfix = ""
        self._next = self._step_after(self.n)
        self._closed = False

    def _step_after(self, n):
        if not self.total:
            return None
        step = max(1, -(-self.total // 10))
        return (n // step + 1) * step

    def _line(self):
        total = f"/{self.total} ({100 * self.n / self.total:.0f} %)" if self.total else ""
        post = f", {self.postfix}" if self.postfix else ""
        print(f"{self.desc + ': ' if self.desc else ''}{self.n}{total} {self.unit}{post}", file=self.file,
              flush=True)

    def update(self, n=1):
        self.n += n
        if self._next is not None and self.n >= self._next and self.n < self.total:
            self._line()
            self._next = self._step_after(self.n)

    def set_description(self, desc=None, refresh=True):
        self.desc = desc or ""

    def set_postfix_str(self, s="", refresh=True):
        self.postfix = s

    def close(self):
        if not self._closed:
            self._closed = True
            self._line()

    def __iter__(self):
        try:
            for item in self.iterable:
                yield item
                self.update(1)
        finally:
            self.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _is_tty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def progress(iterable=None, total=None, desc="", unit="it", initial=0, file=None, **tqdm_kwargs):
    """A tqdm bar when ``file`` (default stderr) is a terminal, else a :class:`LineProgress`."""
    file = file or sys.stderr
    if _is_tty(file):
        from tqdm import tqdm

        return tqdm(iterable, total=total, desc=desc, unit=unit, initial=initial, file=file, **tqdm_kwargs)
    return LineProgress(iterable, total=total, desc=desc, unit=unit, initial=initial, file=file)


__all__ = ["LineProgress", "progress"]
