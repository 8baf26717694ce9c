"""Binaries of a native FMU for several platforms: the host's C compiler for the host, the ``ziglang`` wheel
(a complete clang + libc cross toolchain on the package index, the ``cross`` extra) for the others.

Platforms are named as ``--platforms`` takes them; each has its folder in ``binaries/`` under FMI 2.0 and
FMI 3.0:

============== ==================== ============== ===============================================
--platforms    zig target           FMI 2.0 folder FMI 3.0 folder
============== ==================== ============== ===============================================
linux64        x86_64-linux-gnu     linux64        x86_64-linux
win64          x86_64-windows-gnu   win64          x86_64-windows
darwin64       x86_64-macos.11.0    darwin64 (*)   x86_64-darwin
aarch64-linux  aarch64-linux-gnu    aarch64-linux  aarch64-linux
aarch64-darwin aarch64-macos.11.0   darwin64 (*)   aarch64-darwin
============== ==================== ============== ===============================================

macOS binaries need macOS 11 (the first on Apple silicon) or later; Linux ones glibc 2.31 (zig's default for
aarch64-linux-gnu) or later for arm64 Linux. FMI 2.0 standardises only win32/win64, linux32/linux64 and darwin32/darwin64 ("further names can be
introduced by vendors", FMI 2.0.x section 2.3). (*) macOS: FMI 2.0 hosts on Apple silicon load
``darwin64`` (fmpy does), so under FMI 2.0 ``darwin64`` holds one universal (fat) Mach-O with a slice per
requested Mac architecture. arm64 Linux has no FMI 2.0 name and an ELF file holds one architecture, so the
FMI 3.0 name ``aarch64-linux`` is used (a vendor name in FMI 2.0; a host on arm64 Linux must look there).

Every binary is compiled with the same flags (:data:`fmu_plant.native_build.CFLAGS`: C99, -O3, no
fast-math, -ffp-contract=off) and linked without build ids or time stamps, so two builds give the same
bytes; :func:`exported_functions` reads the exports of an ELF, PE or Mach-O file (lief) for the tests: the
FMI functions of the version and, in a Mach-O dylib, the two symbols its linker defines in every dylib
(:data:`MACHO_LINKER_SYMBOLS`), nothing else.
"""

from __future__ import annotations

import os
import re
import shutil
import struct
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from .errors import FMUBuildError

#: the ziglang version tested here (the ``cross`` extra pins it)
ZIG_VERSION = "0.17.1"


@dataclass(frozen=True)
class Target:
    name: str
    zig: str
    fmi2_dir: str
    fmi3_dir: str
    suffix: str
    system: str  # linux | windows | darwin
    arch: str  # x86_64 | aarch64


TARGETS = {t.name: t for t in (
    Target("linux64", "x86_64-linux-gnu", "linux64", "x86_64-linux", ".so", "linux", "x86_64"),
    Target("win64", "x86_64-windows-gnu", "win64", "x86_64-windows", ".dll", "windows", "x86_64"),
    Target("darwin64", "x86_64-macos.11.0", "darwin64", "x86_64-darwin", ".dylib", "darwin", "x86_64"),
    Target("aarch64-linux", "aarch64-linux-gnu", "aarch64-linux", "aarch64-linux", ".so", "linux", "aarch64"),
    Target("aarch64-darwin", "aarch64-macos.11.0", "darwin64", "aarch64-darwin", ".dylib", "darwin", "aarch64"),
)}
ALL = tuple(TARGETS)
#: what the Mach-O linker exports from every dylib besides the code's exports (not names of this project)
MACHO_LINKER_SYMBOLS = frozenset({"_mh_dylib_header", "__dso_handle"})


def host_platform() -> str:
    """The --platforms name of the machine this runs on (built with the host's C compiler)."""
    import platform

    machine = platform.machine().lower()
    arch = "aarch64" if machine in ("aarch64", "arm64") else "x86_64" if machine in ("x86_64", "amd64") else machine
    system = "windows" if sys.platform.startswith("win") else "darwin" if sys.platform == "darwin" else "linux"
    for t in TARGETS.values():
        if t.system == system and t.arch == arch:
            return t.name
    raise FMUBuildError(f"no native FMU binaries for this machine ({system}, {machine}); build on one of "
                        f"{', '.join(ALL)}")


def parse_platforms(text: str | None) -> tuple[str, ...]:
    """``--platforms`` (comma-separated names, ``all``, or None for the host) as names in the table's order."""
    if text is None or text == "":
        return (host_platform(),)
    names = [p.strip() for p in text.split(",") if p.strip()]
    if names == ["all"]:
        return ALL
    bad = [p for p in names if p not in TARGETS]
    if bad or not names:
        raise FMUBuildError(f"--platforms: unknown platform {', '.join(repr(b) for b in bad) or repr(text)}; "
                            f"choose from {', '.join(ALL)} or all")
    return tuple(p for p in ALL if p in names)


def folder(platform: str, fmi: int) -> str:
    t = TARGETS[platform]
    return t.fmi2_dir if fmi == 2 else t.fmi3_dir


def zig_command() -> list[str]:
    """The zig C compiler of the ``ziglang`` wheel, or an FMUBuildError naming the extra."""
    import importlib.util

    if importlib.util.find_spec("ziglang") is None:
        raise FMUBuildError(f"cross-compiling needs the 'cross' extra: pip install 'quadcosim[cross]' "
                            f"(ziglang=={ZIG_VERSION})")
    return [sys.executable, "-m", "ziglang", "cc"]


def compile_flags(platform: str, base_flags, name: str | None = None) -> list[str]:
    """zig's flags for ``platform``: the project's (position independent code on ELF and Mach-O; PE has
    none), ``-s``: no symbol table beyond the exports and no PDB file, and for a Mach-O dylib ``name`` the
    install name ``@rpath/name`` (else the linker records the output's absolute path). zig links reproducibly by itself
    (checked by tests/test_cross_platforms.py): ELF without a build id, PE with /Brepro (the time stamp is
    a hash of the contents), Mach-O with a content-derived UUID. (zig caches its libc per target and per
    these flags: changing them costs a cold build of each libc once.)"""
    t = TARGETS[platform]
    flags = [*(f for f in base_flags if not (t.system == "windows" and f == "-fPIC")), "-s"]
    if t.system == "darwin" and name:
        flags.append(f"-Wl,-install_name,@rpath/{name}")
    return flags


def compile_for(platform: str, sources_dir: Path, c_sources, out: Path, base_flags, cc: str | None = None) -> Path:
    """Compile ``c_sources`` (in ``sources_dir``) into the shared library ``out`` for ``platform``: with the
    host's C compiler (``cc``, ``$CC`` or ``cc``) for the host platform, with zig for every other."""
    out.parent.mkdir(parents=True, exist_ok=True)
    if platform == host_platform():
        compiler = [cc or os.environ.get("CC") or "cc"]
        if shutil.which(compiler[0]) is None:
            raise FMUBuildError(f"C compiler {compiler[0]!r} not found (set $CC)")
        flags = [*base_flags]
    else:
        compiler = [*zig_command(), "-target", TARGETS[platform].zig]
        flags = compile_flags(platform, base_flags, out.name)
    cmd = [*compiler, *flags, "-I.", "-o", str(out.resolve()), *c_sources, "-lm"]
    proc = subprocess.run(cmd, cwd=sources_dir, capture_output=True, text=True)
    if proc.returncode != 0:
        raise FMUBuildError(f"compiling {out.name} for {platform} failed ({' '.join(cmd)}):\n"
                            f"{proc.stdout}{proc.stderr}")
    return out


# ------------------------------------------------------------------------ Mach-O universal binaries
_CPU = {"x86_64": (0x01000007, 3), "aarch64": (0x0100000C, 0)}  # (cputype, cpusubtype)
_ALIGN = 14  # 2^14: the page size of arm64 macOS


def universal_macho(slices: dict[str, bytes]) -> bytes:
    """One fat (universal) Mach-O from thin ones ({arch: bytes}), slices in x86_64, aarch64 order."""
    archs = [a for a in ("x86_64", "aarch64") if a in slices]
    if len(archs) == 1:
        return slices[archs[0]]
    header = struct.pack(">II", 0xCAFEBABE, len(archs))
    offset = 1 << _ALIGN
    entries, body = b"", b""
    for a in archs:
        data = slices[a]
        offset = (offset + (1 << _ALIGN) - 1) & ~((1 << _ALIGN) - 1)
        cputype, sub = _CPU[a]
        entries += struct.pack(">iiIII", cputype, sub, offset, len(data), _ALIGN)
        body += b"\0" * (offset - (1 << _ALIGN) - len(body)) + data
        offset += len(data)
    head = header + entries
    return head + b"\0" * ((1 << _ALIGN) - len(head)) + body


# ------------------------------------------------------------------------ inspection (tests)
def fmi_function_names(fmi: int) -> set[str]:
    """Every function the FMI ``fmi``.0 headers shipped with fmpy declare for export."""
    import fmpy

    header = (Path(fmpy.__file__).resolve().parent / "c-code" / f"fmi{fmi}Functions.h").read_text()
    return set(re.findall(rf"FMI{fmi}_Export\s+fmi{fmi}\w+TYPE\s+(fmi{fmi}\w+)\s*;", header))


def exported_functions(path: os.PathLike | str) -> dict[str, set[str]]:
    """{architecture: exported symbol names} of an ELF, PE or Mach-O (universal: every slice) file."""
    import lief

    lief.logging.disable()  # its parser logs the optional Mach-O parts it does not find
    out = {}
    fat = lief.MachO.parse(str(path)) if lief.is_macho(str(path)) else None
    binaries = list(fat) if fat is not None else [lief.parse(str(path))]
    for b in binaries:
        if isinstance(b, lief.MachO.Binary):
            arch = {lief.MachO.Header.CPU_TYPE.X86_64: "x86_64",
                    lief.MachO.Header.CPU_TYPE.ARM64: "aarch64"}.get(b.header.cpu_type, str(b.header.cpu_type))
            names = {s.name[1:] if s.name.startswith("_") else s.name for s in b.exported_symbols}
        elif isinstance(b, lief.PE.Binary):
            arch = {lief.PE.Header.MACHINE_TYPES.AMD64: "x86_64",
                    lief.PE.Header.MACHINE_TYPES.ARM64: "aarch64"}.get(b.header.machine, str(b.header.machine))
            names = {e.name for e in b.get_export().entries} if b.has_exports else set()
        else:
            arch = {lief.ELF.ARCH.X86_64: "x86_64", lief.ELF.ARCH.AARCH64: "aarch64"}.get(
                b.header.machine_type, str(b.header.machine_type))
            names = {s.name for s in b.exported_symbols}
        out[arch] = names
    return out


# ------------------------------------------------------------------------ builders
def platform_names(platforms) -> tuple[str, ...]:
    """``platforms`` as names: ``--platforms`` text, a sequence of names, or None (the host's)."""
    if platforms is None or isinstance(platforms, str):
        return parse_platforms(platforms)
    return parse_platforms(",".join(platforms))


def with_platforms(build, options: dict, platforms, build_dir=None):
    """(build function, stamp options, build folder) of a native FMU builder ``build(target, platforms=...)``
    for ``platforms``: None leaves all three as they are (the host's binary); otherwise the options record
    the platforms and a stamped build goes to ``build_dir/platforms-<names>`` beside the host-only one."""
    if platforms is None:
        return build, options, build_dir
    names = platform_names(platforms)

    def build_for(target, _build=build, _names=names):
        return _build(target, platforms=_names)

    sub = None if build_dir is None else Path(build_dir) / ("platforms-" + "+".join(names))
    return build_for, {**options, "platforms": list(names)}, sub


def add_platforms_argument(p) -> None:
    """``--platforms`` of the native FMU builders (build-fmu, build-controller-fmu, export-policy-fmu, ...)."""
    p.add_argument("--platforms", metavar="LIST",
                   help="native FMU: a binary for each of these platforms, comma-separated from linux64, win64, "
                        "darwin64, aarch64-linux, aarch64-darwin, or 'all' (default: this machine's; the others "
                        "need the 'cross' extra: pip install 'quadcosim[cross]')")
