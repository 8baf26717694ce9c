"""The journal of a sweep: one JSON line per finished point, keyed by the point hash.

An interrupted sweep resumes by skipping the hashes already in ``DIR/journal.jsonl``. A line
that is JSON but not a point record (no ``point_hash`` or ``status``, a list, ...) is not a
journal this project wrote: :meth:`Journal.load` stops with a :class:`SweepError` naming the
file and the line instead of guessing; so does a journal path that is a folder.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from .common import SweepError

#: the statuses a point record may have
STATUSES = ("ok", "failed")


def record_problem(rec) -> str | None:
    """What makes ``rec`` (one parsed journal line) not a point record, or None."""
    if not isinstance(rec, dict):
        return f"expected a record (a JSON object), got a {type(rec).__name__}"
    if not isinstance(rec.get("point_hash"), str):
        return "a record without a point_hash string"
    if rec.get("status") not in STATUSES:
        return f"a record without a status ({' or '.join(STATUSES)}), got {str(rec.get('status'))[:40]!r}"
    for key, typ in (("metrics", dict), ("error_type", str), ("error", str)):
        if key in rec and not isinstance(rec[key], typ):
            return f"{key}: expected a {typ.__name__}, got a {type(rec[key]).__name__}"
    return None


class Journal:
    """Append-only per-point records (JSON lines) keyed by point hash.

    Each record is one ``os.write`` of a whole line on an ``O_APPEND`` descriptor, so a killed
    or interrupted sweep keeps every record it reported (the kernel holds the data); the file
    is fsynced at most every ``sync_every`` seconds and on :meth:`close` (against power loss).
    A line cut by a crash is ignored on resume, and fenced off by a newline before appending.
    """

    def __init__(self, path, sync_every: float = 1.0):
        self.path = Path(path)
        self.sync_every = sync_every
        self._fd = None
        self._synced = 0.0

    def _refuse_folder(self):
        if self.path.is_dir():
            raise SweepError(f"{self.path}: is a folder, not a sweep journal (move it away or use another --out)")

    def load(self) -> dict:
        """{point hash: record} of every complete line (a line cut by a crash is skipped)."""
        done = {}
        self._refuse_folder()
        if not self.path.exists():
            return done
        try:
            with open(self.path, "rb") as f:
                for number, line in enumerate(f, 1):
                    if not line.endswith(b"\n"):
                        break  # cut line (interrupted write)
                    try:
                        rec = json.loads(line)
                    except ValueError:
                        continue  # a cut line fenced off by the newline written before appending
                    except RecursionError:
                        raise SweepError(f"{self.path}: line {number}: a value nested too deeply; not a journal of "
                                         "quadcosim sweep (move it away or use another --out)") from None
                    problem = record_problem(rec)
                    if problem is not None:
                        raise SweepError(f"{self.path}: line {number}: {problem}; not a journal of quadcosim "
                                         "sweep (move it away or use another --out)")
                    done[rec["point_hash"]] = rec
        except OSError as e:
            raise SweepError(f"{self.path}: cannot read the journal: {e.strerror}") from None
        return done

    def open(self):
        self._refuse_folder()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fd = os.open(self.path, os.O_RDWR | os.O_APPEND | os.O_CREAT, 0o644)
        except OSError as e:
            raise SweepError(f"{self.path}: cannot open the journal: {e.strerror}") from None
        size = os.fstat(self._fd).st_size
        if size and os.pread(self._fd, 1, size - 1) != b"\n":
            os.write(self._fd, b"\n")
        self._synced = time.monotonic()
        return self

    def append(self, record: dict):
        if self._fd is None:
            self.open()
        os.write(self._fd, (json.dumps(record, allow_nan=True, default=str) + "\n").encode())
        now = time.monotonic()
        if now - self._synced >= self.sync_every:
            os.fsync(self._fd)
            self._synced = now

    def close(self):
        if self._fd is not None:
            try:
                os.fsync(self._fd)
            finally:
                os.close(self._fd)
                self._fd = None

    def __enter__(self):
        return self.open() if self._fd is None else self

    def __exit__(self, *exc):
        self.close()
