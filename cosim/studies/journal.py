"""The journal of a sweep: one JSON line per finished point, keyed by the point hash.

An interrupted sweep resumes by skipping the hashes already in ``DIR/journal.jsonl``. What is believed:

* only the last line can be cut (a crash in the middle of its write leaves it without its newline): it is
  ignored, and cut off the file when the journal is opened for appending. Any other line that is not
  JSON, or JSON but not a point record (no ``point_hash`` or ``status``, a list, ...), is not a journal
  this project wrote: :meth:`Journal.load` stops with a :class:`SweepError` naming the file and the line
  instead of guessing; so does a journal path that is a folder or a symbolic link (it is never followed:
  ``O_NOFOLLOW``, like the lock file), and a line longer than :data:`MAX_LINE` bytes (a record is a few
  hundred bytes: a longer line is never read into memory whole);
* a record is used for the point whose hash it is filed under only if it names that point's values
  (:func:`matching`; the run checks it): a record copied under another point's hash is not the
  point's result.

One sweep at a time per output folder: :class:`JournalLock` (``DIR/journal.lock``, holding the
owner's PID) is taken before anything is read or written; a second sweep on the same folder stops at
once with a :class:`SweepError` naming the PID that holds it (exit 2). The lock is an ``flock`` on
that file, which the kernel releases however the owner ends (``kill -9`` too): a lock file left by
a process that is gone (a stale PID) is simply taken over. Where ``flock`` is not available the
file is created exclusively and a stale PID (no such process) is taken over.
"""

from __future__ import annotations

import errno
import json
import os
import sys
import time
from pathlib import Path

from ..result_folder import pid_alive
from .common import SweepError
from .table import Record

#: the statuses a point record may have
STATUSES = ("ok", "failed")
#: the lock file of a sweep's output folder
LOCK = "journal.lock"
#: the longest journal line read (bytes, newline included); a point's record is a few hundred bytes
MAX_LINE = 1 << 20
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_NOT_OURS = "not a journal of quadcosim sweep (move it away or use another --out)"


def matching(rec: dict, point) -> bool:
    """True if ``rec`` is the record of ``point`` (its id and values), not only filed under its hash."""
    from .points import canonical_json

    return rec.get("point_id") == point.id and canonical_json(rec.get("values")) == canonical_json(point.values)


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
    A last line cut by a crash is ignored on resume, and cut off before appending.
    """

    def __init__(self, path, sync_every: float = 1.0):
        self.path = Path(path)
        self.sync_every = sync_every
        self._fd = None
        self._synced = 0.0
        self.lines: dict = {}

    def _refuse_folder(self):
        if self.path.is_symlink():
            raise SweepError(f"{self.path}: is a symbolic link; a sweep's journal is never followed through a "
                             "link (move it away or use another --out)")
        if self.path.is_dir():
            raise SweepError(f"{self.path}: is a folder, not a sweep journal (move it away or use another --out)")

    def _open_fd(self, flags):
        try:
            return os.open(self.path, flags | _NOFOLLOW, 0o644)
        except OSError as e:
            if e.errno == errno.ELOOP:
                self._refuse_folder()
            raise

    def load(self) -> dict:
        """{point hash: record} of every complete line (a cut last line is skipped); :attr:`lines` gives the
        line number of each hash's record."""
        done, self.lines = {}, {}
        for number, rec in self.records():
            done[rec["point_hash"]] = rec
            self.lines[rec["point_hash"]] = number
        return done

    def records(self):
        """(line number, record) of every complete line, one at a time (a cut last line is skipped; any other
        line that is not a record is a :class:`SweepError`)."""
        self._refuse_folder()
        if not self.path.exists():
            return
        try:
            fd = self._open_fd(os.O_RDONLY)
        except OSError as e:
            raise SweepError(f"{self.path}: cannot read the journal: {e.strerror}") from None
        with os.fdopen(fd, "rb") as f:
            number = 0
            while True:
                try:
                    line = f.readline(MAX_LINE + 1)
                except OSError as e:
                    raise SweepError(f"{self.path}: cannot read the journal: {e.strerror}") from None
                if not line:
                    break
                number += 1
                if len(line) > MAX_LINE:
                    raise SweepError(f"{self.path}: line {number}: longer than {MAX_LINE} bytes (a point's record "
                                     f"is a few hundred); {_NOT_OURS}")
                if not line.endswith(b"\n"):
                    break  # the last line, cut by a crash in its write
                try:
                    rec = json.loads(line)
                except ValueError:
                    raise SweepError(f"{self.path}: line {number}: not JSON (only the last line of a journal can be "
                                     f"cut by a crash, and it has no newline); {_NOT_OURS}") from None
                except RecursionError:
                    raise SweepError(f"{self.path}: line {number}: a value nested too deeply; {_NOT_OURS}") from None
                problem = record_problem(rec)
                if problem is not None:
                    raise SweepError(f"{self.path}: line {number}: {problem}; {_NOT_OURS}")
                yield number, rec

    def open(self):
        """Open for appending (created if absent); a cut last line is cut off the file first."""
        self._refuse_folder()
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._fd = self._open_fd(os.O_RDWR | os.O_APPEND | os.O_CREAT)
        except OSError as e:
            raise SweepError(f"{self.path}: cannot open the journal: {e.strerror}") from None
        size = os.fstat(self._fd).st_size
        if size and os.pread(self._fd, 1, size - 1) != b"\n":
            tail = os.pread(self._fd, min(size, MAX_LINE + 1), max(0, size - MAX_LINE - 1))
            cut = tail.rfind(b"\n")
            if cut < 0 and size > MAX_LINE:
                self.close()
                raise SweepError(f"{self.path}: its last line is longer than {MAX_LINE} bytes; {_NOT_OURS}")
            os.ftruncate(self._fd, max(0, size - len(tail)) + cut + 1)
        self._synced = time.monotonic()
        return self

    def append(self, record: dict):
        if self._fd is None:
            self.open()
        data = (json.dumps(record, allow_nan=True, default=str) + "\n").encode()
        if len(data) > MAX_LINE:  # an enormous error message: the record keeps its start (load reads it back)
            record = {**record, "error": str(record.get("error", ""))[:4000] + " ... (cut)", "metrics": {}}
            data = (json.dumps(record, allow_nan=True, default=str) + "\n").encode()[-MAX_LINE:]
        view = memoryview(data)
        while view:  # one write of the whole line (a short write is continued)
            view = view[os.write(self._fd, view):]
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


class JournalLock:
    """The exclusive right of one sweep to an output folder: ``DIR/journal.lock`` with its PID."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.path = self.folder / LOCK
        self._fd = None

    def _busy(self, pid) -> SweepError:
        who = f"PID {pid}" if pid else "another process"
        return SweepError(f"{self.folder}: another sweep ({who}) is running with this output folder "
                          f"(lock {self.path}); wait for it to end or use another --out")

    def _read_pid(self, fd=None):
        try:
            if fd is not None:
                text = os.pread(fd, 32, 0)
            else:
                with open(self.path, "rb") as f:
                    text = f.read(32)
            return int(text.split()[0])
        except (OSError, ValueError, IndexError):
            return None

    def acquire(self):
        """Take the lock or raise :class:`SweepError` (held by a live sweep)."""
        import fcntl

        if self.path.is_dir() or self.path.is_symlink():
            raise SweepError(f"{self.path}: is not a lock file of quadcosim sweep (move it away or use "
                             "another --out)")
        for _ in range(20):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o644)
            except OSError as e:
                raise SweepError(f"{self.path}: cannot create the sweep's lock file: {e.strerror}") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as e:
                if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    pid = self._read_pid(fd)
                    os.close(fd)
                    raise self._busy(pid) from None
                os.close(fd)  # no flock here (some network file systems): exclusive creation instead
                return self._acquire_by_pid()
            # the owner that just released it may have removed the file: hold the file at the path
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if not same:
                os.close(fd)
                continue
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            self._fd = fd
            return self
        raise self._busy(self._read_pid())

    def _acquire_by_pid(self):
        for _ in range(20):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                pid = self._read_pid()
                if pid is not None and pid != os.getpid() and pid_alive(pid):
                    raise self._busy(pid) from None
                try:  # a stale PID (or a file being written right now: then the next try sees its PID)
                    if pid is not None:
                        self.path.unlink()
                    else:
                        time.sleep(0.05)
                except FileNotFoundError:
                    pass
                continue
            os.write(fd, f"{os.getpid()}\n".encode())
            self._fd = fd
            return self
        raise self._busy(self._read_pid())

    def release(self):
        if self._fd is not None:
            try:
                self.path.unlink()  # while still holding it (see acquire: the path is checked)
            except FileNotFoundError:
                pass
            finally:
                os.close(self._fd)
                self._fd = None

    def __enter__(self):
        return self.acquire()

    def __exit__(self, *exc):
        self.release()


def matching_records(journal, points) -> dict:
    """The journal's records of ``points``, read line by line: a record filed under a point's hash that does
    not name that point (:func:`~.journal.matching`) is not used (said on stderr; the point runs again)."""
    by_hash = {p.hash: p for p in points}
    out, foreign = {}, {}
    for number, rec in journal.records():
        p = by_hash.get(rec["point_hash"])
        if p is None:
            continue  # another sweep's, or of another plant FMU: not this sweep's point
        if matching(rec, p):
            out[p.hash] = Record(rec)  # what the table and the metadata read (the rest stays in the file)
            foreign.pop(p.hash, None)
        else:
            out.pop(p.hash, None)
            foreign[p.hash] = number
    if foreign:
        first = min(foreign.values())
        print(f"{journal.path}: {len(foreign)} record(s) filed under a point's hash do not name that point "
              f"(line {first}{' and others' if len(foreign) > 1 else ''}): not used, their points run again",
              file=sys.stderr)
    return out
