"""Third hardening round, planted code and careless umasks: a built artefact (an FMU, the compiled stepping
loop's shared library) is trusted only when its own bytes match what was recorded at its build and no
folder on its path can be written by another user; artefacts get fixed modes whatever the umask; what
fails the check is rebuilt; ``build-fmu`` builds where the runs look (fmikit/trust.py, fmikit/stamp.py)."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fmikit.errors import FMUBuildError
from fmikit.stamp import ensure_built, source_digest, stamp_path

ROOT = Path(__file__).resolve().parents[1]
needs_cc = pytest.mark.skipif(shutil.which(os.environ.get("CC") or "cc") is None, reason="no C compiler")
posix = pytest.mark.skipif(not hasattr(os, "getuid"), reason="POSIX owners and modes")


def digest_path(target):
    return Path(target).with_name(Path(target).name + ".sha256")


def untrusted_reason(path):
    from fmikit.trust import untrusted_reason

    return untrusted_reason(path)


def _builder(calls, content=b"PK fmu bytes"):
    def build(target):
        calls.append(target)
        Path(target).write_bytes(content)
    return build


@pytest.fixture
def sources(tmp_path):
    a = tmp_path / "src" / "a.c"
    a.parent.mkdir()
    a.write_text("int x;\n")
    return [a]


def _private(tmp_path, name="build"):
    d = tmp_path / name
    d.mkdir()
    os.chmod(d, 0o755)
    return d


def test_a_truncated_or_replaced_artefact_is_rebuilt(sources, tmp_path):
    target, calls = _private(tmp_path) / "X.fmu", []
    ensure_built(target, sources, _builder(calls))
    assert len(calls) == 1 and digest_path(target).is_file()
    target.write_bytes(b"")  # truncated to 0 bytes (a full disk, a killed copy): the stamp still says "current"
    ensure_built(target, sources, _builder(calls))
    assert len(calls) == 2 and target.read_bytes() == b"PK fmu bytes"
    target.write_bytes(b"another file of the same size")
    ensure_built(target, sources, _builder(calls))
    assert len(calls) == 3 and target.read_bytes() == b"PK fmu bytes"
    ensure_built(target, sources, _builder(calls))
    assert len(calls) == 3  # current and intact: not rebuilt


@posix
@pytest.mark.parametrize("mode", [0o777, 0o775, 0o757])
def test_a_build_folder_others_can_write_is_refused_with_a_message(sources, tmp_path, mode):
    folder = _private(tmp_path)
    target, calls = folder / "X.fmu", []
    ensure_built(target, sources, _builder(calls))
    os.chmod(folder, mode)
    with pytest.raises(FMUBuildError, match=r"writable by (others|its group).*chmod go-w"):
        ensure_built(target, sources, _builder(calls))
    assert len(calls) == 1
    os.chmod(folder, 0o755)
    # an ancestor counts too (a folder above the build folder that others can write)
    os.chmod(tmp_path, mode)
    try:
        assert untrusted_reason(target) is not None
    finally:
        os.chmod(tmp_path, 0o755)
    assert untrusted_reason(target) is None


@posix
def test_sticky_tmp_is_an_acceptable_ancestor_but_not_other_users_files(sources, tmp_path):
    assert untrusted_reason("/tmp/nonexistent-quadcosim-x/y.fmu") is None  # /tmp: 1777, root's
    if os.getuid() != 0:
        pytest.skip("chown to another user needs root")
    folder = _private(tmp_path)
    target, calls = folder / "X.fmu", []
    ensure_built(target, sources, _builder(calls))
    os.chown(target, 54321, 54321)  # a file of another user, planted in our folder
    with pytest.raises(FMUBuildError, match="another user"):
        ensure_built(target, sources, _builder(calls))


@posix
@pytest.mark.parametrize("mask", [0o000, 0o002, 0o077])
def test_artefacts_and_build_folders_get_fixed_modes_whatever_the_umask(sources, tmp_path, mask):
    old = os.umask(mask)
    try:
        target, calls = tmp_path / "new" / "deeper" / "X.fmu", []
        ensure_built(target, sources, _builder(calls))
        ensure_built(target, sources, _builder(calls))  # trusted: the folders it made are not refused
    finally:
        os.umask(old)
    assert len(calls) == 1
    for p in (target, stamp_path(target), digest_path(target)):
        assert stat.S_IMODE(p.stat().st_mode) == 0o644, p
    for d in (tmp_path / "new", tmp_path / "new" / "deeper"):
        assert stat.S_IMODE(d.stat().st_mode) == 0o755, d


_PLANTED_C = r"""
#include <stdio.h>
__attribute__((constructor)) static void planted(void) {
    FILE *f = fopen(MARKER, "w"); if (f) { fputs("ran", f); fclose(f); }
}
long qc_run(void) { return 0; }
"""


@posix
@needs_cc
def test_a_planted_loop_library_in_a_world_writable_build_dir_is_not_loaded(tmp_path, capsys):
    from cosim import native_loop

    folder = tmp_path / "shared"
    (folder / "native-loop").mkdir(parents=True)
    os.chmod(folder, 0o777)
    os.chmod(folder / "native-loop", 0o777)
    marker = tmp_path / "PLANTED_CODE_RAN"
    src = tmp_path / "planted.c"
    src.write_text(_PLANTED_C)
    cc = os.environ.get("CC") or "cc"
    so = folder / "native-loop" / f"fixed_step_loop{native_loop._SUFFIX}"
    subprocess.run([cc, "-shared", "-fPIC", f'-DMARKER="{marker}"', "-o", str(so), str(src)], check=True)
    # the stamp anyone can compute (sources + options), and even a matching artefact digest
    stamp_path(so).write_text(source_digest([native_loop.LOOP_SOURCE], {"cc": cc, "flags": list(native_loop.FLAGS)})
                              + "\n")
    import hashlib

    digest_path(so).write_text(hashlib.sha256(so.read_bytes()).hexdigest() + "\n")
    native_loop._LIBRARY.pop(str(folder), None)
    lib, why = native_loop.library(folder)
    native_loop._LIBRARY.pop(str(folder), None)
    assert lib is None and "writable by others" in why, why
    assert not marker.exists(), "the planted library was loaded and ran"
    assert "Python loop runs instead" in capsys.readouterr().err


@posix
@needs_cc
def test_the_loop_library_built_under_umask_000_is_0755(tmp_path):
    from cosim import native_loop

    old = os.umask(0)
    try:
        folder = tmp_path / "b"
        native_loop._LIBRARY.pop(str(folder), None)
        lib, why = native_loop.library(folder)
        native_loop._LIBRARY.pop(str(folder), None)
    finally:
        os.umask(old)
    assert lib is not None, why
    so = folder / "native-loop" / f"fixed_step_loop{native_loop._SUFFIX}"
    assert stat.S_IMODE(so.stat().st_mode) == 0o755
    assert stat.S_IMODE((folder / "native-loop").stat().st_mode) == 0o755


@pytest.mark.e2e
def test_build_fmu_builds_where_the_runs_look_and_repairs_a_truncated_fmu(tmp_path):
    build = tmp_path / "cache"
    env = {**os.environ, "QUADCOSIM_BUILD_DIR": str(build), "MPLBACKEND": "Agg"}
    p = subprocess.run([sys.executable, "-m", "quadcosim", "build-fmu"], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    fmu = build / "PlanarQuadrotor.fmu"
    assert fmu.is_file() and not (tmp_path / "build").exists()
    mtime = fmu.stat().st_mtime_ns
    code = ("from fmu_plant.build import ensure_fmu; import os; p = ensure_fmu('python'); "
            "print(p, os.stat(p).st_mtime_ns)")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=300, check=True).stdout.split()
    assert out == [str(fmu), str(mtime)]  # the runs use the FMU built on purpose (not rebuilt)
    fmu.write_bytes(b"")  # truncated: the next run rebuilds it instead of failing with "not a zip"
    subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                   timeout=300, check=True)
    assert zipfile.is_zipfile(fmu)
    help_text = subprocess.run([sys.executable, "-m", "quadcosim", "build-fmu", "--help"], env=env,
                               capture_output=True, text=True, timeout=60).stdout
    assert "PlanarQuadrotorNative.fmu" in help_text and "QUADCOSIM_BUILD_DIR" in help_text


@posix
def test_a_build_on_purpose_to_out_gets_fixed_modes_under_umask_000(sources, tmp_path):
    from fmikit.stamp import build_on_purpose

    old = os.umask(0)
    try:
        target = build_on_purpose(tmp_path / "dist" / "X.fmu", "X.fmu", sources, _builder([]))
    finally:
        os.umask(old)
    assert stat.S_IMODE(target.stat().st_mode) == 0o644
    assert stat.S_IMODE(target.parent.stat().st_mode) == 0o755
