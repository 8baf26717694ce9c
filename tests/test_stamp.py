"""The one build-and-stamp helper (fmikit/stamp.py) and the three FMUs built through it."""

from __future__ import annotations

import pytest

from fmikit.errors import FMUBuildError
from fmikit.stamp import ensure_built, source_digest, stamp_path


@pytest.fixture
def sources(tmp_path):
    a, b = tmp_path / "a.py", tmp_path / "b.c"
    a.write_text("x = 1\n")
    b.write_text("int main(void) { return 0; }\n")
    return [a, b]


def _builder(calls, content=b"fmu bytes"):
    def build(target):
        calls.append(target)
        target.write_bytes(content)
        return target
    return build


def test_digest_follows_contents_names_order_and_options(sources, tmp_path):
    a, b = sources
    d = source_digest(sources, {"cc": "cc"})
    assert d == source_digest(list(sources), {"cc": "cc"}) and len(d) == 64
    assert d != source_digest([b, a], {"cc": "cc"})
    assert d != source_digest(sources, {"cc": "clang"})
    assert d != source_digest(sources)
    renamed = tmp_path / "c.py"
    renamed.write_bytes(a.read_bytes())
    assert source_digest([a]) != source_digest([renamed])  # the file's name is part of the digest
    a.write_text("x = 2\n")
    assert d != source_digest(sources, {"cc": "cc"})
    # contents are length-prefixed: moving bytes from one file to the next changes the digest
    a.write_text("ab")
    b.write_text("c")
    d1 = source_digest(sources)
    a.write_text("a")
    b.write_text("bc")
    assert source_digest(sources) != d1


def test_ensure_built_rebuilds_only_when_inputs_change(sources, tmp_path):
    target, calls = tmp_path / "out" / "X.fmu", []
    target.parent.mkdir()
    assert ensure_built(target, sources, _builder(calls), {"o": 1}) == target
    assert len(calls) == 1 and target.read_bytes() == b"fmu bytes"
    assert stamp_path(target).read_text().strip() == source_digest(sources, {"o": 1})
    ensure_built(target, sources, _builder(calls), {"o": 1})
    assert len(calls) == 1  # current: not rebuilt
    ensure_built(target, sources, _builder(calls), {"o": 2})
    assert len(calls) == 2  # other options
    sources[1].write_text("changed\n")
    ensure_built(target, sources, _builder(calls), {"o": 2})
    assert len(calls) == 3  # other sources
    target.unlink()
    ensure_built(target, sources, _builder(calls), {"o": 2})
    assert len(calls) == 4 and target.exists()  # the FMU itself gone
    stamp_path(target).unlink()
    ensure_built(target, sources, _builder(calls), {"o": 2})
    assert len(calls) == 5  # the stamp gone
    assert sorted(p.name for p in target.parent.iterdir()) == ["X.fmu", "X.fmu.sha256", "X.fmu.src-sha256"]  # no tmp


def test_failed_build_leaves_no_stamp(sources, tmp_path):
    target, calls = tmp_path / "X.fmu", []
    ensure_built(target, sources, _builder(calls))
    sources[0].write_text("changed\n")

    def broken(t):
        raise FMUBuildError("compiler exploded")

    with pytest.raises(FMUBuildError, match="compiler exploded"):
        ensure_built(target, sources, broken)
    assert not stamp_path(target).exists()  # the old FMU is not vouched for any more
    ensure_built(target, sources, _builder(calls))
    assert len(calls) == 2
    with pytest.raises(FMUBuildError, match="left no file"):
        ensure_built(tmp_path / "Y.fmu", sources, lambda t: None)
    assert not stamp_path(tmp_path / "Y.fmu").exists()
    with pytest.raises(FMUBuildError, match="missing.py"):
        ensure_built(tmp_path / "Z.fmu", [tmp_path / "missing.py"], _builder(calls))


def test_pd_fmu_is_built_once_with_the_bytes_of_a_direct_build(tmp_path, pd_fmu):
    from controllers.fmu_build import build_inputs, ensure_pd_fmu
    from fmikit.fmu_archive import pythonfmu_options

    path = ensure_pd_fmu(tmp_path)
    assert path == tmp_path / "PDController.fmu"
    assert path.read_bytes() == pd_fmu.read_bytes()
    assert stamp_path(path).read_text().strip() == source_digest(build_inputs(), pythonfmu_options())
    mtime = path.stat().st_mtime_ns
    assert ensure_pd_fmu(tmp_path) == path and path.stat().st_mtime_ns == mtime


def test_plant_fmu_is_built_once_with_the_bytes_of_a_direct_build(tmp_path, plant_fmu):
    from fmu_plant.build import ensure_fmu
    from fmu_plant.python_build import build_inputs, build_options

    path = ensure_fmu("python", tmp_path)
    assert path == tmp_path / "PlanarQuadrotor.fmu" and path.read_bytes() == plant_fmu.read_bytes()
    assert stamp_path(path).read_text().strip() == source_digest(build_inputs(), build_options())
    mtime = path.stat().st_mtime_ns
    assert ensure_fmu("python", tmp_path) == path and path.stat().st_mtime_ns == mtime
    with pytest.raises(FMUBuildError, match="expected 'python', 'native' or 'native-fmi3', got 'java'"):
        ensure_fmu("java", tmp_path)


def test_native_digest_follows_the_compiler(monkeypatch):
    from fmu_plant.native_build import native_source_digest

    monkeypatch.setenv("CC", "cc")
    d = native_source_digest()
    monkeypatch.setenv("CC", "clang")
    assert native_source_digest() != d


def test_builders_do_not_import_each_other():
    """fmu_plant.build (ensure_fmu) sits above both plant builders; neither imports it."""
    import ast
    from pathlib import Path

    import fmikit
    import fmu_plant

    here = {"fmu_plant": Path(fmu_plant.__file__).parent, "fmikit": Path(fmikit.__file__).parent}
    for name in ("fmu_plant/python_build", "fmu_plant/native_build", "fmikit/fmu_archive", "fmikit/stamp"):
        package, module = name.split("/")
        tree = ast.parse((here[package] / f"{module}.py").read_text())
        imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        imported |= {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        assert not imported & {"build", "fmu_plant.build"}, name


def _write_many(dest, n=150):
    from fmikit.fmu_archive import write_reproducible_zip

    entries = {"modelDescription.xml": b"<fmiModelDescription/>\n", "resources/big.bin": bytes(range(256)) * 2000}
    for _ in range(n):
        write_reproducible_zip(dest, entries)
    return dest.read_bytes()


def test_concurrent_archive_writes_do_not_mix(tmp_path):
    """Two processes (e.g. two sweep workers building the same FMU) write one archive at once."""
    import multiprocessing
    import zipfile
    from concurrent.futures import ProcessPoolExecutor

    dest = tmp_path / "Same.fmu"
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        results = list(pool.map(_write_many, [dest, dest]))
    with zipfile.ZipFile(dest) as z:
        assert z.testzip() is None and z.read("resources/big.bin") == bytes(range(256)) * 2000
    assert results[0] == results[1] == dest.read_bytes()
    assert [p.name for p in tmp_path.iterdir()] == ["Same.fmu"]
