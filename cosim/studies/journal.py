"""The journal of a sweep: one JSON line per finished point, keyed by the point hash.

An interrupted sweep resumes by skipping the hashes already in ``DIR/journal.jsonl``.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path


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

    def load(self) -> dict:
        done = {}
        if not self.path.exists():
            return done
        with open(self.path, "rb") as f:
            for line in f:
                if not line.endswith(b"\n"):
                    break  # cut line (interrupted write)
                try:
                    rec = json.loads(line)
                except ValueError:
                    continue
                if isinstance(rec, dict) and "point_hash" in rec:
                    done[rec["point_hash"]] = rec
        return done

    def open(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fd = os.open(self.path, os.O_RDWR | os.O_APPEND | os.O_CREAT, 0o644)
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
