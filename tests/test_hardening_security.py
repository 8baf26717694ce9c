"""Security of the input the project opens (docs/decisions.md, "Hardening: input the project opens"): archives, SSP and FMU files, XML, paths from data.

Every archive goes through :mod:`fmikit.archive`: a hostile member is refused, naming the
archive and the member, before anything is written; a zip bomb is refused from its central
directory; XML with a DTD (XXE, entity bombs) is refused; extraction folders have paths safe
for pythonfmu's resource URI. The CLI turns each refusal into one message and exit code 2.
"""

from __future__ import annotations

import math
import os
import shutil
import stat
import struct
import subprocess
import sys
import zipfile
import zlib
from pathlib import Path

import pytest

from cosim.interop.ssp_export import export_ssp
from cosim.interop.ssp_format import SSD_NAME, SSPError
from cosim.interop.ssp_load import load_ssp
from fmikit import archive
from fmikit.archive import ArchiveError, check_archive, safe_extract
from fmikit.errors import QuadcosimError, SimulationError

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = {"name": "sec", "duration": 0.05, "setpoint": {"x": 1.0, "y": 0.5}, "controller": {"type": "pd"}}


def cli(*args, env=None, cwd=None):
    e = dict(os.environ, PYTHONHASHSEED="0", MPLBACKEND="Agg")
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", "quadcosim", *map(str, args)], capture_output=True, text=True,
                          env=e, cwd=cwd or ROOT, timeout=300)


# ---------------------------------------------------------------- a zip writer that can lie
def _dos(date=(1980, 1, 1, 0, 0, 0)):
    return (date[3] << 11) | (date[4] << 5) | (date[5] // 2), ((date[0] - 1980) << 9) | (date[1] << 5) | date[2]


def write_raw_zip(path, members):
    """A zip of ``members``: (name, payload, method, size, crc, external_attr) with payload written
    as is (already compressed for method 8), zip64 sizes, so headers may declare anything."""
    out = bytearray()
    central = bytearray()
    t, d = _dos()
    for name, payload, method, size, crc, attr in members:
        n = name.encode("utf-8")
        extra = struct.pack("<HHQQ", 1, 16, size, len(payload))
        offset = len(out)
        out += struct.pack("<IHHHHHIIIHH", 0x04034B50, 45, 0x800, method, t, d, crc, 0xFFFFFFFF, 0xFFFFFFFF,
                           len(n), len(extra)) + n + extra + payload
        central += struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, (3 << 8) | 45, 45, 0x800, method, t, d, crc,
                               0xFFFFFFFF, 0xFFFFFFFF, len(n), len(extra), 0, 0, 0, attr, offset) + n + extra
    cd_offset = len(out)
    out += central
    z64 = len(out)
    k = len(members)
    out += struct.pack("<IQHHIIQQQQ", 0x06064B50, 44, 45, 45, 0, 0, k, k, len(central), cd_offset)
    out += struct.pack("<IIQI", 0x07064B50, 0, z64, 1)
    out += struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, 0xFFFF, 0xFFFF, 0xFFFFFFFF, 0xFFFFFFFF, 0)
    Path(path).write_bytes(bytes(out))
    return Path(path)


def stored(name, data, attr=(0o100644 << 16)):
    return (name, data, 0, len(data), zlib.crc32(data), attr)


def zeros_member(name, size):
    """A real deflate stream of ``size`` zero bytes (a bomb), built from one compressed 64 MiB block."""
    block = 64 << 20
    assert size % block == 0
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    part = c.compress(bytes(block)) + c.flush(zlib.Z_FULL_FLUSH)
    crc = 0
    for _ in range(size // block):
        crc = zlib.crc32(bytes(block), crc)
    return (name, part * (size // block) + c.flush(), 8, size, crc, 0o100644 << 16)


@pytest.fixture(scope="module")
def ssp(plant_fmu, pd_fmu, tmp_path_factory):
    return export_ssp(SCENARIO, tmp_path_factory.mktemp("secssp") / "loop.ssp", plant_fmu=plant_fmu, pd_fmu=pd_fmu)


def _members(path):
    with zipfile.ZipFile(path) as z:
        return [(i.filename, z.read(i)) for i in z.infolist()]


def with_extra(src, out, extra, replace=None):
    """``src`` rewritten (stored) with ``extra`` raw members added and members in ``replace`` swapped."""
    members = [stored(n, (replace or {}).get(n, data)) for n, data in _members(src)]
    return write_raw_zip(out, members + list(extra))


# ---------------------------------------------------------------- hostile members
HOSTILE = [
    ("../../EVIL", "'..' in the path"),
    ("resources/../../EVIL", "'..' in the path"),
    ("/tmp/EVIL_ABS", "absolute path"),
    ("C:/EVIL", "drive or device letter"),
    ("..\\..\\EVIL", "backslash"),
    ("resources\\EVIL", "backslash"),
    ("a/\x01b", "control character"),
]


@pytest.mark.parametrize("name, why", HOSTILE)
def test_hostile_member_names_are_refused_before_anything_is_written(tmp_path, name, why):
    z = write_raw_zip(tmp_path / "a.zip", [stored("ok.txt", b"fine"), stored(name, b"evil")])
    dest = tmp_path / "out" / "deep" / "er"
    with pytest.raises(ArchiveError, match=why) as e:
        safe_extract(z, dest)
    assert e.value.archive == str(z) and e.value.member == name
    assert str(z) in str(e.value) and repr(name) in str(e.value)
    assert isinstance(e.value, QuadcosimError)
    assert not (tmp_path / "out").exists()  # nothing written, not even the good member
    assert not Path("/tmp/EVIL_ABS").exists()


def test_symlinks_devices_duplicates_and_clashes_are_refused(tmp_path):
    cases = {
        "symbolic link": [stored("link", b"/etc/passwd", attr=(0o120777 << 16))],
        "not a regular file": [stored("fifo", b"", attr=(0o010644 << 16))],
        "duplicate of member 'a.txt'": [stored("a.txt", b"1"), stored("a.txt", b"2")],
        "duplicate of member 'A.txt'": [stored("A.txt", b"1"), stored("./a.TXT", b"2")],
        "also the folder of other members": [stored("d", b"file"), stored("d/x", b"2")],
    }
    for why, members in cases.items():
        z = write_raw_zip(tmp_path / "c.zip", members)
        with pytest.raises(ArchiveError, match=why):
            safe_extract(z, tmp_path / "never")
        with pytest.raises(ArchiveError, match=why):
            check_archive(z)
        assert not (tmp_path / "never").exists()


def test_a_symlink_member_is_never_followed(tmp_path):
    """The classic two-step: a link to a folder outside, then a file through the link."""
    outside = tmp_path / "outside"
    outside.mkdir()
    z = write_raw_zip(tmp_path / "l.zip", [stored("lnk", str(outside).encode(), attr=(0o120777 << 16)),
                                           stored("lnk/pwned", b"x")])
    with pytest.raises(ArchiveError, match="symbolic link"):
        safe_extract(z)
    assert list(outside.iterdir()) == []


def test_a_2_gib_bomb_in_a_small_ssp_is_refused_without_extracting(ssp, tmp_path):
    bomb = with_extra(ssp, tmp_path / "bomb.ssp", [zeros_member("resources/big.bin", 2 << 30)])
    size = bomb.stat().st_size
    assert 2e6 < size < 4e6  # the package is small...
    with zipfile.ZipFile(bomb) as z:  # ...and its member really inflates to 2 GiB (read a little of it)
        info = z.getinfo("resources/big.bin")
        assert info.file_size == 2 << 30
        with z.open(info) as f:
            assert f.read(1 << 20) == bytes(1 << 20)
    before = shutil.disk_usage(tmp_path).used
    with pytest.raises(SSPError, match=r"member 'resources/big.bin': declares 2147483648 bytes") as e:
        load_ssp(bomb)
    assert str(bomb) in str(e.value)
    assert shutil.disk_usage(tmp_path).used - before < 50e6
    r = cli("run-ssp", bomb, "--engine", "libcosim")
    assert r.returncode == 2, r.stderr
    assert "resources/big.bin" in r.stderr and "Traceback" not in r.stderr


def test_total_size_and_ratio_limits(tmp_path, monkeypatch):
    z = tmp_path / "t.zip"
    with zipfile.ZipFile(z, "w", zipfile.ZIP_DEFLATED) as f:
        for i in range(3):
            f.writestr(f"m{i}", os.urandom(400))
    assert check_archive(z, max_total=1200) == ["m0", "m1", "m2"]
    with pytest.raises(ArchiveError, match=r"member 'm2': the members declare more than 1000 bytes in all"):
        safe_extract(z, tmp_path / "o", max_total=1000)
    assert not (tmp_path / "o").exists()
    # a ratio above MAX_RATIO (2 MiB of zeros deflate ~1000:1) is refused, an ordinary one is not
    with zipfile.ZipFile(tmp_path / "r.zip", "w", zipfile.ZIP_DEFLATED) as f:
        f.writestr("zeros", bytes(2 << 20))
        f.writestr("text", b"small and repetitive " * 1000)
    with pytest.raises(ArchiveError, match=r"member 'zeros'.*ratio above 200"):
        check_archive(tmp_path / "r.zip")


def test_a_member_longer_than_declared_is_cut_off(tmp_path):
    data = os.urandom(5000)
    z = write_raw_zip(tmp_path / "lie.zip", [("m", data, 0, 100, zlib.crc32(data[:100]), 0o100644 << 16)])
    out = safe_extract(z, tmp_path / "o")
    assert (out / "m").read_bytes() == data[:100]  # never more than the declared size


# ---------------------------------------------------------------- SSP: both engines
def test_traversal_in_an_ssp_is_refused_by_both_engines(ssp, tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("original")
    rel = os.path.relpath(victim, archive.extraction_root() / "ssp_x_y")
    bad = with_extra(ssp, tmp_path / "trav.ssp", [stored(rel, b"overwritten")])
    with pytest.raises(SSPError, match=r"member '.*victim.txt': '..' in the path"):
        load_ssp(bad)
    for engine in ("master", "libcosim"):
        r = cli("run-ssp", bad, "--engine", engine)
        assert r.returncode == 2, (engine, r.stderr)
        assert str(bad) in r.stderr and "victim.txt" in r.stderr and "Traceback" not in r.stderr
        assert victim.read_text() == "original"


def test_traversal_inside_an_fmu_inside_an_ssp_is_refused_by_both_engines(ssp, plant_fmu, tmp_path):
    victim = tmp_path / "victim2.txt"
    victim.write_text("original")
    fmu = with_extra(plant_fmu, tmp_path / "evil.fmu", [stored("../../../../../../../../.." + str(victim),
                                                               b"overwritten")])
    members = dict(_members(ssp))
    bad = with_extra(ssp, tmp_path / "nested.ssp", [],
                     replace={"resources/PlanarQuadrotor.fmu": fmu.read_bytes()})
    assert set(dict(_members(bad))) == set(members)
    with pytest.raises(SSPError, match=r"component 'plant': FMU 'resources/PlanarQuadrotor.fmu': member "
                                       r"'\.\./.*victim2.txt': '..' in the path"):
        load_ssp(bad)
    from cosim.interop.libcosim import LibcosimSystem

    with pytest.raises(SimulationError, match="victim2.txt"):
        LibcosimSystem.from_ssp(bad, 1e-3)
    for engine in ("master", "libcosim"):
        r = cli("run-ssp", bad, "--engine", engine)
        assert r.returncode == 2 and "victim2.txt" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert victim.read_text() == "original"


def test_ssp_is_extracted_once_for_libcosim(ssp, monkeypatch):
    from cosim.interop import libcosim, ssp_load, ssp_run

    calls = []
    real = ssp_load.safe_extract

    def counting(path, *a, **kw):
        calls.append(Path(path).name)
        return real(path, *a, **kw)

    monkeypatch.setattr(ssp_load, "safe_extract", counting)
    monkeypatch.setattr(libcosim, "safe_extract", counting)
    res = ssp_run.run_ssp_libcosim(ssp)
    assert calls == ["loop.ssp"]
    assert len(res["time"]) == 50


def _edit_ssd(ssp, out, old, new, count=1):
    members = dict(_members(ssp))
    text = members[SSD_NAME].decode()
    assert old in text, old
    return with_extra(ssp, out, [], replace={SSD_NAME: text.replace(old, new, count).encode()})


@pytest.mark.parametrize("old, new, expected", [
    ('<ssv:Real value="0.18"', '<ssv:Integer value="inf"', r"parameter 'm' \(ssv:Integer value\): expected an "
                                                            r"integer, got 'inf'"),
    ('<ssv:Real value="0.18"', '<ssv:Integer value="99999999999"', r"outside the 32-bit range"),
    ('<ssv:Real value="0.18"', '<ssv:Real value="nan"', r"parameter 'm' \(ssv:Real value\): expected a finite "
                                                         r"number, got 'nan'"),
    ('<ssv:Real value="0.18"', '<ssv:Boolean value="maybe"', r"expected true or false, got 'maybe'"),
    ('baseStepSize="0.001"', 'baseStepSize="0"', r"ssd:DefaultExperiment/ssd:Annotations/"
                                                 r"osp:FixedStepAlgorithm baseStepSize: '0' must be > 0"),
    ('baseStepSize="0.001"', 'baseStepSize="NaN"', r"baseStepSize: expected a finite number, got 'NaN'"),
    ('baseStepSize="0.001"', 'baseStepSize="-1e-3"', r"baseStepSize: '-1e-3' must be > 0"),
    ('stopTime="0.05"', 'stopTime="inf"', r"ssd:DefaultExperiment stopTime: expected a finite number, got 'inf'"),
    ('stopTime="0.05"', 'stopTime="NaN"', r"stopTime: expected a finite number, got 'NaN'"),
    ('stopTime="0.05"', 'stopTime="-1"', r"stopTime: '-1' must be after startTime 0.0"),
    ('startElement="plant" startConnector="x"', 'startElement="plant" startConnector="xx"',
     r"connection \d+ \(plant.xx -> pd.x\): unknown connector 'xx' of component 'plant'"),
    ('source="resources/PDController.fmu"', 'source="../../../etc/passwd"',
     r"component 'pd': source '../../../etc/passwd': leaves the SSP's folder"),
    ('source="resources/PDController.fmu"', 'source="/etc/passwd"', r"component 'pd': source '/etc/passwd': must be "
                                                                    r"a relative path"),
])
def test_bad_ssp_values_are_ssp_errors_with_their_element(ssp, tmp_path, old, new, expected):
    bad = _edit_ssd(ssp, tmp_path / "bad.ssp", old, new)
    with pytest.raises(SSPError, match=expected) as e:
        load_ssp(bad)
    assert str(bad) in str(e.value)


def test_ssd_with_a_dtd_is_refused(ssp, tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("TOPSECRET")
    xxe = (f'<?xml version="1.0"?>\n<!DOCTYPE x [<!ENTITY e SYSTEM "file://{secret}">]>\n'
           '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
           'version="1.0" name="&e;"><ssd:System name="s"/></ssd:SystemStructureDescription>')
    bad = with_extra(ssp, tmp_path / "xxe.ssp", [], replace={SSD_NAME: xxe.encode()})
    with pytest.raises(SSPError, match=r"SystemStructure.ssd: XML with a document type declaration") as e:
        load_ssp(bad)
    assert "TOPSECRET" not in str(e.value)


# ---------------------------------------------------------------- run-ssp flags
@pytest.mark.parametrize("flags, message", [
    (["--step", "0"], "argument --step: expected a finite number > 0, got '0'"),
    (["--step", "-0.001"], "argument --step: expected a finite number > 0, got '-0.001'"),
    (["--step", "nan"], "argument --step: expected a finite number > 0, got 'nan'"),
    (["--stop", "nan"], "argument --stop: expected a finite number, got 'nan'"),
    (["--stop", "inf"], "argument --stop: expected a finite number, got 'inf'"),
    (["--stop", "-1"], "--stop: -1.0 must be after the start time 0.0 s"),
    (["--stop", "0"], "--stop: 0.0 must be after the start time 0.0 s"),
])
def test_run_ssp_flags_are_checked(ssp, flags, message):
    for engine in ("master", "libcosim"):
        r = cli("run-ssp", ssp, "--engine", engine, *flags)
        assert r.returncode == 2, r.stdout
        assert message in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert r.stdout == ""


def test_run_ssp_with_good_flags_runs_the_asked_steps(ssp):
    from cosim.interop.ssp_run import run_ssp

    res = run_ssp(ssp, step_size=0.0005, stop_time=0.02)
    assert len(res.time) == 41 and math.isclose(res.time[-1], 0.02)
    with pytest.raises(SSPError, match=r"step_size: 0 must be a finite number > 0"):
        run_ssp(ssp, step_size=0)
    with pytest.raises(SSPError, match=r"more than 10000000 communication steps"):
        run_ssp(ssp, step_size=1e-9, stop_time=1.0)


# ---------------------------------------------------------------- FMU input
XXE_MD = """<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE fmiModelDescription [<!ENTITY e SYSTEM "file://{secret}">]>
<fmiModelDescription fmiVersion="2.0" modelName="&e;" guid="{{1}}"><CoSimulation modelIdentifier="m"/>
<ModelVariables/><ModelStructure/></fmiModelDescription>"""
LAUGHS = ('<?xml version="1.0"?>\n<!DOCTYPE lolz [<!ENTITY lol "lol">'
          + "".join(f'<!ENTITY lol{i} "{("&lol" + (str(i - 1) if i > 1 else "") + ";") * 10}">' for i in range(1, 10))
          + ']>\n<fmiModelDescription fmiVersion="2.0" modelName="&lol9;" guid="x"/>')


def _bad_fmus(tmp_path, plant_fmu):
    secret = tmp_path / "secret.txt"
    secret.write_text("TOPSECRET")
    folder = tmp_path / "folder.fmu"
    folder.mkdir()
    notzip = tmp_path / "notzip.fmu"
    notzip.write_text("hello")
    xxe = with_extra(plant_fmu, tmp_path / "xxe.fmu", [],
                     replace={"modelDescription.xml": XXE_MD.format(secret=secret).encode()})
    laughs = with_extra(plant_fmu, tmp_path / "laughs.fmu", [], replace={"modelDescription.xml": LAUGHS.encode()})
    return {
        "missing": (tmp_path / "nope.fmu", "no such FMU"),
        "folder": (folder, "member 'modelDescription.xml': missing or not a regular file"),
        "not a zip": (notzip, "not a zip archive"),
        "xxe": (xxe, "XML with a document type declaration"),
        "billion laughs": (laughs, "XML with a document type declaration"),
    }


def test_bad_fmu_files_are_clear_errors(tmp_path, plant_fmu):
    from fmu_plant.plant_fmu import PlantFMU

    for what, (path, message) in _bad_fmus(tmp_path, plant_fmu).items():
        with pytest.raises(SimulationError, match=message) as e:
            PlantFMU(path)
        assert str(path) in str(e.value), what
        assert "TOPSECRET" not in str(e.value)


def test_bad_fmu_flags_exit_2_with_one_message(tmp_path, plant_fmu):
    scenario = ROOT / "scenarios" / "paper" / "step_x.yaml"
    for what, (path, message) in _bad_fmus(tmp_path, plant_fmu).items():
        for args in (["run", scenario, "--fmu", path, "--out", tmp_path / "r", "--no-plot"],
                     ["export-crosscheck", "--fmu", path, "--out", tmp_path / "x"]):
            r = cli(*args)
            assert r.returncode == 2, (what, args[0], r.stderr[-2000:])
            assert message in r.stderr and "Traceback" not in r.stderr and "TOPSECRET" not in r.stderr, r.stderr


def test_an_fmu_flag_naming_a_fifo_or_a_device_is_one_line_not_a_hang(tmp_path):
    """--fmu naming something that is not a file (a FIFO would block a reader forever, /dev/zero never ends)."""
    fifo = tmp_path / "pipe.fmu"
    os.mkfifo(fifo)
    scenario = ROOT / "scenarios" / "paper" / "step_x.yaml"
    for path in (fifo, Path("/dev/zero")):
        r = cli("run", scenario, "--fmu", path, "--out", tmp_path / "r", "--no-plot")
        assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr[-2000:]
        assert f"{path}: not an FMU file" in r.stderr, r.stderr


def test_extraction_never_uses_a_path_pythonfmu_cannot_take(tmp_path, plant_fmu):
    """TMPDIR with 'é#%': pythonfmu's wrapper segfaults on such a resource URI; the runtime extracts
    elsewhere (a safe candidate) and the run works."""
    bad_tmp = tmp_path / "é#%tmp"
    bad_tmp.mkdir()
    code = ("import sys; from fmu_plant.plant_fmu import PlantFMU; from fmikit.archive import is_safe_path\n"
            f"f = PlantFMU({str(plant_fmu)!r})\nassert is_safe_path(f.unzip_dir), f.unzip_dir\n"
            "print(f.unzip_dir, f.step([1.0, 0, 0, 0, 0], 0.0, 0.01)[1]); f.close()")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                       env=dict(os.environ, TMPDIR=str(bad_tmp)), timeout=120)
    assert r.returncode == 0, r.stderr
    folder, y = r.stdout.split()
    assert "é" not in folder and not folder.startswith(str(bad_tmp))
    # y after 10 ms with u1 = 1 N (below the weight m g): the free fall of an independent formula
    from fmu_plant.core.params import PlantParams

    p = PlantParams()
    a = 1.0 / p.m - p.g
    assert float(y) == pytest.approx(0.5 * a * 0.01 ** 2, rel=1e-9)
    assert list(bad_tmp.iterdir()) == []
    r = cli("run-ssp", "--help", env={"TMPDIR": str(bad_tmp)})
    assert r.returncode == 0


def test_an_extracted_fmu_folder_with_an_unsafe_path_is_refused(tmp_path, plant_fmu):
    from fmu_plant.plant_fmu import PlantFMU

    folder = safe_extract(plant_fmu, tmp_path / "ré#sult")
    with pytest.raises(SimulationError, match="holds characters other than"):
        PlantFMU(folder)


def test_no_extraction_root_is_a_clear_error(monkeypatch, tmp_path):
    bad = tmp_path / "é"
    bad.mkdir()
    monkeypatch.setattr(archive, "_candidate_roots", lambda: iter([bad, tmp_path / "%x"]))
    with pytest.raises(ArchiveError, match=r"no temporary folder whose path holds only .* Set TMPDIR"):
        archive.extraction_root()


def test_folders_of_ended_processes_are_removed_not_those_of_running_ones(tmp_path):
    code = ("import os, sys; from fmikit.archive import new_extraction_dir\n"
            "d = new_extraction_dir('fmu'); (d / 'f').write_text('x'); print(d, flush=True)\n"
            "sys.stdin.read() if sys.argv[1] == 'wait' else os._exit(9)")
    env = dict(os.environ, TMPDIR=str(tmp_path))
    killed = subprocess.run([sys.executable, "-c", code, "die"], capture_output=True, text=True, cwd=ROOT,
                            env=env, timeout=60)
    dead_dir = Path(killed.stdout.strip())
    running = subprocess.Popen([sys.executable, "-c", code, "wait"], stdout=subprocess.PIPE, stdin=subprocess.PIPE,
                               text=True, cwd=ROOT, env=env)
    try:
        live_dir = Path(running.stdout.readline().strip())
        assert dead_dir.parent == tmp_path / f"quadcosim-{os.getuid()}"
        assert not dead_dir.exists()  # the second process removed what the killed one left
        assert live_dir.exists()
        third = subprocess.run([sys.executable, "-c", code, "die"], capture_output=True, text=True, cwd=ROOT,
                               env=env, timeout=60)
        assert third.returncode == 9
        assert live_dir.exists() and (live_dir / "f").read_text() == "x"  # a running process keeps its folder
    finally:
        running.communicate("", timeout=30)
    assert stat.S_IMODE(dead_dir.parent.stat().st_mode) == 0o700


# ---------------------------------------------------------------- paths from data
SWEEP = "base: {base}\nvary:\n  initial_state.phi: {{values: [0.1, 0.2]}}\n"


@pytest.mark.parametrize("name", ["/abs/dir", "../x", "a/b", "..", ".hidden", "x\\y", "é"])
def test_a_sweep_name_is_one_safe_folder_name(tmp_path, name):
    from cosim.studies.spec import load_sweep

    base = ROOT / "scenarios" / "paper" / "step_x.yaml"
    f = tmp_path / "s.yaml"
    f.write_text(f"name: {name!r}\n" + SWEEP.format(base=base))
    with pytest.raises(QuadcosimError, match=r"name: .* must be one folder name") as e:
        load_sweep(f)
    assert str(f) in str(e.value)
    r = cli("sweep", f, "--workers", "1", "--quiet", cwd=tmp_path)
    assert r.returncode == 2 and "must be one folder name" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]  # nothing written anywhere near


def test_a_sweep_name_from_the_file_stem_becomes_safe(tmp_path):
    from cosim.studies.spec import load_sweep

    f = tmp_path / "my sweep#1 é.yaml"
    f.write_text(SWEEP.format(base=ROOT / "scenarios" / "paper" / "step_x.yaml"))
    assert load_sweep(f).name == "my_sweep_1__"


def _table_scenario(folder: Path, file: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    s = folder / "s.yaml"
    s.write_text(f"name: s\nduration: 1\ncontroller:\n  type: open_loop\n"
                 f"  inputs: {{u1: {{type: table, file: {file!r}, column: u1}}}}\n")
    return s


def test_table_files_outside_the_scenario_folder_are_refused_without_echo(tmp_path):
    from cosim.scenario import load_scenario
    from fmikit.errors import ScenarioError

    secret = tmp_path / "secret.csv"
    secret.write_text("TOPSECRET,u1\n0,1\n")
    sub = tmp_path / "sc"
    (sub / "data").mkdir(parents=True)
    (sub / "data" / "link.csv").symlink_to(secret)
    (sub / "data" / "zero.csv").symlink_to("/dev/zero")
    for file in ("/etc/passwd", "../secret.csv", str(secret), "data/link.csv", "data/zero.csv", "data/../../secret.csv"):
        s = _table_scenario(sub, file)
        with pytest.raises(ScenarioError, match=r"controller.inputs.u1.file: .* is outside the scenario's folder") as e:
            load_scenario(s)
        assert "TOPSECRET" not in str(e.value) and "root:" not in str(e.value)
        r = cli("run", s, "--out", tmp_path / "out", "--no-plot")
        assert r.returncode == 2 and "outside the scenario's folder" in r.stderr, r.stderr
        assert not (tmp_path / "out").exists()
        assert "TOPSECRET" not in r.stderr and "root:" not in r.stderr and "Traceback" not in r.stderr


def test_table_files_inside_load_and_bad_encodings_are_messages(tmp_path):
    from cosim.scenario import load_scenario
    from fmikit.errors import ScenarioError

    sub = tmp_path / "sc"
    (sub / "data").mkdir(parents=True)
    (sub / "data" / "t.csv").write_text("time,u1\n0,1.5\n1,2.5\n")
    sc = load_scenario(_table_scenario(sub, "data/t.csv"))
    assert sc.controller.inputs["u1"].file == "data/t.csv"
    (sub / "data" / "latin.csv").write_bytes("time,u1\n0,1\n# d\xe9j\xe0\n".encode("latin-1"))
    with pytest.raises(ScenarioError, match=r"line 3: not UTF-8 text \(byte 0xe9\)"):
        load_scenario(_table_scenario(sub, "data/latin.csv"))
    (sub / "data" / "wide.csv").write_text("time," + ",".join(f"c{i}" * 30 for i in range(50)) + "\n0," + "1," * 50
                                           + "\n")
    with pytest.raises(ScenarioError) as e:
        load_scenario(_table_scenario(sub, "data/wide.csv"))
    assert len(str(e.value)) < 1500  # the header is shown shortened, not echoed whole
