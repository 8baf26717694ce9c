"""Safe reading of the zip archives the project opens (FMUs, SSP packages): :func:`safe_extract`.

Every archive from outside is checked member by member BEFORE anything is written
(:func:`check_archive`), and each refusal is an :class:`ArchiveError` naming the archive and
the member:

* names that are empty, absolute (``/x``, ``\\x``), carry a drive or device letter (``C:``),
  hold a backslash, a NUL or another control character, or a ``..`` component;
* symbolic links and other non-regular members (the Unix mode in the zip's external
  attributes), encrypted members;
* duplicates (also when they differ only in letter case or by ``./``), a file that is also the
  folder of another member;
* more than :data:`MAX_MEMBERS` members, a member or a total above :data:`MAX_TOTAL_BYTES`
  (declared sizes; the bytes written are counted as well and may not exceed them), a member
  whose declared size is more than :data:`MAX_RATIO` times its compressed size (a zip bomb is
  refused from its central directory, without inflating it).

Extraction goes into a fresh folder under :func:`extraction_root`, a per-user folder whose path
holds only ``A-Z a-z 0-9 . _ - ~ /`` and spaces: FMI hands the FMU its resource folder as a
``file:`` URI, and pythonfmu's wrapper crashes (segfault in ``fmi2Instantiate``) on any
percent-escape but ``%20``, so a temporary folder such as ``/tmp/é#%`` is never used (the next
candidate is, or an error says why none fits). Each process holds a lock file there for as
long as it runs; the folders of processes that ended without removing them (killed runs) are
removed when the next process creates its first folder.

XML from an archive (``modelDescription.xml``, ``SystemStructure.ssd``) is read by
:func:`parse_xml`: a document type declaration (the carrier of external entities, XXE, and of
entity expansion bombs) is refused before any entity is expanded, and the size is bounded.
"""

from __future__ import annotations

import os
import re
import shutil
import stat
import tempfile
import xml.etree.ElementTree as ET
import xml.parsers.expat
import zipfile
import zlib
from pathlib import Path, PurePosixPath

from .errors import QuadcosimError

#: most members an archive may hold
MAX_MEMBERS = 10_000
#: most bytes one archive may extract to (all members together, declared and written)
MAX_TOTAL_BYTES = 512 * 1024 * 1024
#: most a member's size may exceed its compressed size (deflate reaches ~1000 only on degenerate data)
MAX_RATIO = 200
#: members smaller than this are not held to MAX_RATIO (a short text compresses well)
RATIO_FREE_BYTES = 1024 * 1024
#: most bytes of an XML document read from an archive
MAX_XML_BYTES = 16 * 1024 * 1024

_SAFE_PATH = re.compile(r"^[A-Za-z0-9._~/ -]*$")
_DRIVE = re.compile(r"^[A-Za-z]:")
_DEAD_SWEPT = False
#: what zipfile raises on a corrupt archive (headers, compression, CRC)
_ZIP_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, ValueError, NotImplementedError,
               OverflowError, UnicodeDecodeError)
_OWNER = None


class ArchiveError(QuadcosimError, ValueError):
    """An archive (FMU, SSP) is refused: ``archive`` names the file, ``member`` the entry (or None)."""

    def __init__(self, archive, member, problem):
        self.archive = str(archive)
        self.member = member
        self.problem = problem
        where = f"member {member!r}: " if member is not None else ""
        super().__init__(f"{archive}: {where}{problem}")


# ---------------------------------------------------------------- paths
def is_safe_path(path: os.PathLike | str) -> bool:
    """True if ``path`` holds only characters that pass unescaped (or as ``%20``) into a file URI."""
    return bool(_SAFE_PATH.match(str(path)))


def _unsafe_chars(path) -> str:
    return "".join(sorted({c for c in str(path) if not _SAFE_PATH.match(c)}))


def _candidate_roots():
    yield Path(tempfile.gettempdir())
    yield Path("/tmp")
    yield Path("/var/tmp")
    yield Path.home() / ".cache"


def extraction_root() -> Path:
    """The per-user folder extractions go into (created 0700; only safe characters in its path)."""
    tried = []
    uid = os.getuid() if hasattr(os, "getuid") else 0
    for base in _candidate_roots():
        try:
            base = base.resolve()
        except OSError:
            continue
        root = base / f"quadcosim-{uid}"
        if not is_safe_path(root):
            tried.append(f"{base} (holds {_unsafe_chars(root)!r})")
            continue
        try:
            root.mkdir(mode=0o700, parents=True, exist_ok=True)
            st = os.lstat(root)
        except OSError as e:
            tried.append(f"{base} ({e.strerror})")
            continue
        if stat.S_ISLNK(st.st_mode) or not stat.S_ISDIR(st.st_mode) or \
                (hasattr(os, "getuid") and st.st_uid != uid):
            tried.append(f"{root} (not a folder of this user)")
            continue
        return root
    raise ArchiveError("extraction", None,
                       "no temporary folder whose path holds only A-Z a-z 0-9 . _ - ~ / and spaces (FMUs get "
                       "their resource folder as a file URI, and pythonfmu's wrapper crashes on escapes); tried "
                       + "; ".join(tried) + ". Set TMPDIR to such a folder")


def _owner_token(root: Path) -> str:
    """This process's token: ``owner_<token>.lock`` in ``root`` stays locked (flock) while it runs.

    The lock file is locked before it is linked into place, so a visible lock file that can be
    locked belongs to a process that ended (flock works across PID namespaces, PIDs do not).
    """
    global _OWNER
    if _OWNER is not None and _OWNER[0] == root:
        return _OWNER[1]
    import fcntl
    import secrets

    while True:
        token = secrets.token_hex(6)
        tmp = root / f".owner_{token}.tmp"
        fd = os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_RDWR | getattr(os, "O_NOFOLLOW", 0), 0o600)
        fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            os.link(tmp, root / f"owner_{token}.lock")  # never replaces another process's lock file
        except FileExistsError:
            os.close(fd)
            continue
        finally:
            os.unlink(tmp)
        break
    _OWNER = (root, token, fd)  # the descriptor stays open (and locked) until the process ends
    return token


def remove_dead_extractions(root: Path | None = None) -> int:
    """Remove the folders that ended processes left in :func:`extraction_root`; return how many."""
    import fcntl

    root = root or extraction_root()
    mine = _owner_token(root)
    dead = set()
    for lock in root.glob("owner_*.lock"):
        token = lock.name[len("owner_"):-len(".lock")]
        if token == mine:
            continue
        try:
            fd = os.open(lock, os.O_RDWR | getattr(os, "O_NOFOLLOW", 0))
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        dead.add((token, lock, fd))
    removed = 0
    for d in root.iterdir():
        m = re.match(r"^[a-z]+_([A-Za-z0-9]+)_", d.name)
        if m and any(m.group(1) == t for t, _, _ in dead) and d.is_dir() and not d.is_symlink():
            shutil.rmtree(d, ignore_errors=True)
            removed += 1
    for _, lock, fd in dead:
        lock.unlink(missing_ok=True)
        os.close(fd)
    return removed


def new_extraction_dir(kind: str = "fmu") -> Path:
    """A fresh empty folder ``<root>/<kind>_<owner token>_<random>`` (the caller removes it).

    The first call of a process removes what ended processes left behind (killed runs).
    """
    global _DEAD_SWEPT
    root = extraction_root()
    token = "x"
    if hasattr(os, "fork"):  # flock: POSIX only
        token = _owner_token(root)
        if not _DEAD_SWEPT:
            _DEAD_SWEPT = True
            remove_dead_extractions(root)
    return Path(tempfile.mkdtemp(prefix=f"{kind}_{token}_", dir=root))


# ---------------------------------------------------------------- members
def _member_problem(info: zipfile.ZipInfo) -> str | None:
    name = info.filename
    if not name or name in ("/", "./"):
        return "empty name"
    if any(ord(c) < 32 or ord(c) == 127 for c in name):
        return "control character in the name"
    if "\\" in name:
        return "backslash in the name (zip paths use '/')"
    if name.startswith("/"):
        return "absolute path"
    if _DRIVE.match(name) or ":" in name:
        return "drive or device letter (':') in the name"
    parts = name.rstrip("/").split("/")
    if ".." in parts:
        return "'..' in the path (it would leave the extraction folder)"
    if len(name.encode("utf-8", "replace")) > 1024 or any(len(p.encode("utf-8", "replace")) > 255 for p in parts):
        return "name too long (more than 255 bytes in a folder or file name, or 1024 in all)"
    if info.flag_bits & 0x1:
        return "encrypted member"
    mode = (info.external_attr >> 16) & 0xFFFF
    if mode and info.create_system == 3:  # Unix attributes: the file type is in the mode
        kind = stat.S_IFMT(mode)
        if kind == stat.S_IFLNK:
            return "symbolic link"
        if kind not in (0, stat.S_IFREG, stat.S_IFDIR):
            return f"not a regular file or folder (mode {oct(mode)})"
    return None


def _key(name: str) -> str:
    return str(PurePosixPath(*[p for p in name.split("/") if p not in ("", ".")])).lower()


def check_members(zf: zipfile.ZipFile, archive, max_total: int = MAX_TOTAL_BYTES) -> list[zipfile.ZipInfo]:
    """Every member of ``zf`` checked (names, kinds, duplicates, sizes); return them, or raise."""
    infos = zf.infolist()
    if len(infos) > MAX_MEMBERS:
        raise ArchiveError(archive, None, f"{len(infos)} members, more than the limit of {MAX_MEMBERS}")
    seen, files, dirs, total = {}, set(), set(), 0
    for info in infos:
        problem = _member_problem(info)
        if problem:
            raise ArchiveError(archive, info.filename, problem)
        key = _key(info.filename)
        if key == ".":
            if info.is_dir():
                continue
            raise ArchiveError(archive, info.filename, "empty name")
        if key in seen:
            raise ArchiveError(archive, info.filename, f"duplicate of member {seen[key]!r}")
        seen[key] = info.filename
        parts = key.split("/")
        dirs.update("/".join(parts[:i]) for i in range(1, len(parts)))
        if info.is_dir():
            dirs.add(key)
            continue
        files.add(key)
        if info.file_size > max_total:
            raise ArchiveError(archive, info.filename, f"declares {info.file_size} bytes, more than the limit "
                                                       f"of {max_total}")
        if info.file_size > RATIO_FREE_BYTES and info.file_size > MAX_RATIO * max(info.compress_size, 1):
            raise ArchiveError(archive, info.filename,
                               f"declares {info.file_size} bytes from {info.compress_size} compressed (ratio "
                               f"above {MAX_RATIO}: a zip bomb?)")
        total += info.file_size
        if total > max_total:
            raise ArchiveError(archive, info.filename, f"the members declare more than {max_total} bytes in all")
    clash = sorted(files & dirs)
    if clash:
        raise ArchiveError(archive, seen[clash[0]], "is a file and also the folder of other members")
    return infos


def _open_zip(archive) -> zipfile.ZipFile:
    path = Path(archive)
    if not path.exists():
        raise ArchiveError(archive, None, "no such file")
    if path.is_dir():
        raise ArchiveError(archive, None, "is a folder, not a zip archive")
    try:
        return zipfile.ZipFile(path)
    except _ZIP_ERRORS as e:
        raise ArchiveError(archive, None, f"not a zip archive ({e})") from None
    except OSError as e:
        raise ArchiveError(archive, None, f"cannot be read ({e.strerror or e})") from None


def check_archive(archive, max_total: int = MAX_TOTAL_BYTES) -> list[str]:
    """Check ``archive`` (see the module docstring) without extracting it; return its member names."""
    with _open_zip(archive) as zf:
        return [i.filename for i in check_members(zf, archive, max_total)]


def read_member(archive, member: str, limit: int = MAX_XML_BYTES) -> bytes:
    """The bytes of one member of a checked archive, at most ``limit`` of them."""
    with _open_zip(archive) as zf:
        check_members(zf, archive)
        try:
            info = zf.getinfo(member)
        except KeyError:
            raise ArchiveError(archive, member, "missing") from None
        if info.file_size > limit:
            raise ArchiveError(archive, member, f"{info.file_size} bytes, more than the limit of {limit}")
        try:
            with zf.open(info) as f:
                return f.read(limit + 1)[:limit]
        except (*_ZIP_ERRORS, OSError) as e:
            raise ArchiveError(archive, member, f"cannot be read ({e})") from None


def safe_extract(archive, dest: os.PathLike | str | None = None, kind: str = "fmu",
                 max_total: int = MAX_TOTAL_BYTES) -> Path:
    """Extract a checked ``archive`` into ``dest`` (an empty folder) or a new folder; return it.

    Nothing is written before every member passed :func:`check_members`; then each file is
    created exclusively (never through an existing file or link) and at most its declared size
    is written. On any failure the new folder is removed and :class:`ArchiveError` raised.
    """
    with _open_zip(archive) as zf:
        infos = check_members(zf, archive, max_total)
        own = dest is None
        out = new_extraction_dir(kind) if own else Path(dest)
        try:
            _write_members(zf, infos, out, archive)
        except BaseException:
            if own:
                shutil.rmtree(out, ignore_errors=True)
            raise
    return out


def _write_members(zf, infos, out: Path, archive) -> None:
    out.mkdir(parents=True, exist_ok=True)
    base = out.resolve()
    for info in infos:
        try:
            _write_member(zf, info, base, archive)
        except OSError as e:
            raise ArchiveError(archive, info.filename, f"cannot be extracted ({e.strerror or e})") from None


def _write_member(zf, info, base: Path, archive) -> None:
    parts = [p for p in info.filename.split("/") if p not in ("", ".")]
    if not parts:
        return
    target = base.joinpath(*parts)
    if base not in target.parents:
        raise ArchiveError(archive, info.filename, "would be written outside the extraction folder")
    if info.is_dir():
        target.mkdir(parents=True, exist_ok=True)
        return
    target.parent.mkdir(parents=True, exist_ok=True)
    if target.parent.resolve() != target.parent:
        raise ArchiveError(archive, info.filename, "its folder resolves elsewhere (a link?)")
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    mode = (info.external_attr >> 16) & 0o777 if info.create_system == 3 else 0
    fd = os.open(target, flags, (mode | 0o600) & 0o755 if mode else 0o644)
    written = 0
    try:
        with os.fdopen(fd, "wb") as f, zf.open(info) as src:
            while chunk := src.read(1 << 20):
                written += len(chunk)
                if written > info.file_size:
                    raise ArchiveError(archive, info.filename, "holds more bytes than it declares")
                f.write(chunk)
    except _ZIP_ERRORS as e:
        raise ArchiveError(archive, info.filename, f"cannot be extracted ({e})") from None
    except OSError as e:
        raise ArchiveError(archive, info.filename, f"cannot be extracted ({e.strerror or e})") from None


# ---------------------------------------------------------------- XML
def check_xml(data: bytes, where, member: str | None = None) -> None:
    """Refuse a document type declaration or entity declaration in ``data`` (XXE, entity bombs);
    errors name ``where`` (the file or archive) and ``member``."""

    def refuse(*_args):
        raise ArchiveError(where, member, "XML with a document type declaration (DTD/entities) is refused")

    parser = xml.parsers.expat.ParserCreate()
    parser.StartDoctypeDeclHandler = refuse
    parser.EntityDeclHandler = refuse
    parser.ExternalEntityRefHandler = refuse
    try:
        parser.Parse(data, True)
    except xml.parsers.expat.ExpatError as e:
        raise ArchiveError(where, member, f"not well-formed XML ({e})") from None
    except (LookupError, ValueError) as e:  # an XML declaration naming an unknown encoding (encoding="inf")
        raise ArchiveError(where, member, f"not well-formed XML ({e})") from None


def parse_xml(data: bytes, where, member: str | None = None) -> ET.Element:
    """The root element of the XML document ``data`` (no DTD, at most :data:`MAX_XML_BYTES`)."""
    if len(data) > MAX_XML_BYTES:
        raise ArchiveError(where, member, f"{len(data)} bytes of XML, more than the limit of {MAX_XML_BYTES}")
    check_xml(data, where, member)
    try:
        return ET.fromstring(data)
    except ET.ParseError as e:
        raise ArchiveError(where, member, f"not well-formed XML ({e})") from None


def read_xml_file(path: os.PathLike | str) -> bytes:
    """The bytes of an XML file, refused above :data:`MAX_XML_BYTES` or if it is not a regular file."""
    path = Path(path)
    try:
        if not path.is_file():
            raise ArchiveError(path, None, "missing or not a regular file")
        with open(path, "rb") as f:
            data = f.read(MAX_XML_BYTES + 1)
    except OSError as e:
        raise ArchiveError(path, None, f"cannot be read ({e.strerror or e})") from None
    if len(data) > MAX_XML_BYTES:
        raise ArchiveError(path, None, f"more than {MAX_XML_BYTES} bytes of XML")
    return data


def read_model_description(fmu: os.PathLike | str):
    """fmpy's model description of an FMU (``.fmu`` file or extracted folder), read safely.

    The archive is checked (:func:`check_archive`) and ``modelDescription.xml`` refused if it
    declares a DTD before fmpy parses it; fmpy's own failures become :class:`ArchiveError`.
    """
    from fmpy import read_model_description as fmpy_read

    fmu = Path(fmu)
    if fmu.is_dir():
        try:
            data = read_xml_file(fmu / "modelDescription.xml")
        except ArchiveError as e:
            raise ArchiveError(fmu, "modelDescription.xml", e.problem) from None
    else:
        data = read_member(fmu, "modelDescription.xml")
    check_xml(data, fmu, "modelDescription.xml")
    try:
        return fmpy_read(str(fmu))
    except Exception as e:  # fmpy raises plain exceptions (schema, attributes)
        text = str(e).strip().splitlines()
        raise ArchiveError(fmu, "modelDescription.xml",
                           f"not a valid FMI model description ({(text[0] if text else type(e).__name__)[:300]})"
                           ) from None
