"""Fuzzing SSP packages (docs/decisions.md, "Hardening: input the project opens"): every generated archive either loads or gives an SSPError whose
problems each say where (the member, the SSD element, the component or connection) on one line -
never another exception, never a file written outside the extraction folder.

The archives are the project's own exported closed loop, mutated by hypothesis (derandomized, the
same archives on every run): member names (traversal, absolute, drive letters, backslashes,
control characters, duplicates), member kinds (symlinks, devices), declared sizes (lies, bombs),
dropped and extra members; XML attribute values and tags of the SSD, DTDs, truncation, junk; the
nested FMUs: their members and their modelDescription.xml.
"""

from __future__ import annotations

import re
import shutil
import struct
import tempfile
import zipfile
import zlib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim.interop.libcosim import _checked_ssp
from cosim.interop.ssp_export import export_ssp
from cosim.interop.ssp_format import SSD_NAME, SSPError
from cosim.interop.ssp_load import load_ssp
from fmikit import archive
from fmikit.archive import extraction_root
from fmikit.errors import SimulationError

N_EXAMPLES = 520
SETTINGS = dict(derandomize=True, deadline=None, database=None, max_examples=N_EXAMPLES,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.function_scoped_fixture])
SCENARIO = {"name": "fuzz", "duration": 0.05, "setpoint": {"x": 1.0, "y": 0.5}, "controller": {"type": "pd"}}
PLANT, PD = "resources/PlanarQuadrotor.fmu", "resources/PDController.fmu"

#: where a problem may say it is: a member, the SSD (its element), a component, connection or input
LOCATION = re.compile(r"^(member '|SystemStructure\.ssd|component '|element |connection \d+ |input |"
                      r"no such file|not a zip archive|expected exactly one component|is a folder|"
                      r"\d+ members, more than)")

WORK = Path(tempfile.mkdtemp(prefix="quadcosim-fuzz-ssp-"))
CANARY = WORK / "canary"  # traversal members aim here


# ---------------------------------------------------------------- raw zip writing (headers may lie)
def write_zip(members) -> bytes:
    """``members`` = [(name, payload, declared size, external attr)], stored, zip64 sizes."""
    out, central = bytearray(), bytearray()
    for name, payload, size, attr in members:
        n = name.encode("utf-8", "surrogatepass")
        extra = struct.pack("<HHQQ", 1, 16, size, len(payload))
        crc = zlib.crc32(payload)
        offset = len(out)
        out += struct.pack("<IHHHHHIIIHH", 0x04034B50, 45, 0x800, 0, 0, 33, crc, 0xFFFFFFFF, 0xFFFFFFFF,
                           len(n), len(extra)) + n + extra + payload
        central += struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, (3 << 8) | 45, 45, 0x800, 0, 0, 33, crc,
                               0xFFFFFFFF, 0xFFFFFFFF, len(n), len(extra), 0, 0, 0, attr, offset) + n + extra
    cd, k = len(out), len(members)
    out += central
    z64 = len(out)
    out += struct.pack("<IQHHIIQQQQ", 0x06064B50, 44, 45, 45, 0, 0, k, k, len(central), cd)
    out += struct.pack("<IIQI", 0x07064B50, 0, z64, 1)
    out += struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, 0xFFFF, 0xFFFF, 0xFFFFFFFF, 0xFFFFFFFF, 0)
    return bytes(out)


REG = 0o100644 << 16


def read_members(data_or_path):
    src = data_or_path if isinstance(data_or_path, Path) else __import__("io").BytesIO(data_or_path)
    with zipfile.ZipFile(src) as z:
        return [[i.filename, z.read(i), i.file_size, REG] for i in z.infolist()]


@pytest.fixture(scope="module")
def base(plant_fmu, pd_fmu):
    ssp = export_ssp(SCENARIO, WORK / "base.ssp", plant_fmu=plant_fmu, pd_fmu=pd_fmu)
    members = read_members(ssp)
    system = load_ssp(ssp)  # the unmutated package loads
    system.close()
    return members


# ---------------------------------------------------------------- mutations
WEIRD_VALUES = st.sampled_from(["", "inf", "-inf", "nan", "NaN", "-1", "0", "1e308", "1e-320", "abc", "1,5",
                                "99999999999999999999", "true", " 0.001 ", "é", "\u202e", "0x10", "&amp;",
                                "../../x", "/etc/passwd", "C:\\x", "plant", "pd", "u1", "x", "input", "output"])
EVIL_NAMES = st.sampled_from(["../canary", "../../../../../../../../.." + str(CANARY), str(CANARY), "C:/x",
                              "c:x", "..\\..\\x", "resources\\x", "a/\x00b", "a/\x07b", "./" + SSD_NAME,
                              SSD_NAME.lower(), "resources/", "/", "", "resources/../../x", "x/../../y",
                              "resources/" + "a" * 300])
XML_TEXT = st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=30)


def _mutate_members(draw, members):
    if not members:
        return [[SSD_NAME, b"", 0, REG]]
    kind = draw(st.sampled_from(["rename", "drop", "add", "symlink", "device", "duplicate", "size", "bomb",
                                 "folder_clash"]))
    i = draw(st.integers(0, len(members) - 1))
    if kind == "rename":
        members[i][0] = draw(st.one_of(EVIL_NAMES, st.text(max_size=20).map(lambda s: "resources/" + s)))
    elif kind == "drop":
        del members[i]
    elif kind == "add":
        members.append([draw(EVIL_NAMES), draw(st.binary(max_size=64)), 0, REG])
        members[-1][2] = len(members[-1][1])
    elif kind == "symlink":
        members[i][3] = 0o120777 << 16
    elif kind == "device":
        members[i][3] = draw(st.sampled_from([0o020644, 0o060644, 0o010644, 0o140644])) << 16
    elif kind == "duplicate":
        members.append(list(members[i]))
        if draw(st.booleans()):
            members[-1][0] = members[-1][0].upper()
    elif kind == "size":
        members[i][2] = draw(st.sampled_from([0, 1, members[i][2] + 1, members[i][2] * 2, 2 ** 31, 2 ** 40]))
    elif kind == "bomb":
        members.append(["resources/bomb.bin", b"\0" * 1024, 2 ** 33, REG])
    else:
        members.append([members[i][0] + "/inner", b"x", 1, REG])
    return members


def _mutate_xml(draw, text: str) -> str:
    kind = draw(st.sampled_from(["attr", "attr", "attr", "drop_attr", "tag", "truncate", "dtd", "junk",
                                 "duplicate_component", "drop_element"]))
    attrs = list(re.finditer(r'(\s)([\w:]+)="([^"]*)"', text))
    if kind in ("attr", "drop_attr") and attrs:
        m = attrs[draw(st.integers(0, len(attrs) - 1))]
        if kind == "attr":
            value = draw(st.one_of(WEIRD_VALUES, XML_TEXT))
            value = value.replace("&", "&amp;").replace('"', "&quot;").replace("<", "&lt;")
            return text[:m.start(3)] + value + text[m.end(3):]
        return text[:m.start()] + text[m.end():]
    if kind == "tag":
        tags = list(re.finditer(r"<(/?)((?:\w+:)?)(\w+)", text))
        if not tags:
            return text
        m = tags[draw(st.integers(0, len(tags) - 1))]
        return text[:m.start(3)] + draw(st.sampled_from(["Component", "Connector", "Foo", "System", "Real",
                                                          "Integer", "Parameter", "ScalarVariable", "CoSimulation",
                                                          "ModelVariables"])) + text[m.end(3):]
    if kind == "truncate":
        return text[:draw(st.integers(0, len(text)))]
    if kind == "dtd":
        ent = draw(st.sampled_from(['<!ENTITY e SYSTEM "file:///etc/passwd">',
                                    '<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;">',
                                    '<!ENTITY % p SYSTEM "http://example.invalid/x.dtd"> %p;']))
        body = text.split("?>", 1)[-1]
        return f'<?xml version="1.0"?>\n<!DOCTYPE x [{ent}]>' + body.replace('name="', 'name="&e;', 1)
    if kind == "junk":
        pos = draw(st.integers(0, len(text)))
        return text[:pos] + draw(st.sampled_from(["\x00", "\xff", "<", "&", "]]>", "<![CDATA[", "é"])) + text[pos:]
    if kind == "duplicate_component":
        m = re.search(r"<ssd:Component .*?</ssd:Component>", text, re.S)
        return text[:m.end()] + m.group(0) + text[m.end():] if m else text
    m = list(re.finditer(r"<ssd:(Connection|Connector|Parameter) [^>]*/>", text))
    if not m:
        return text
    m = m[draw(st.integers(0, len(m) - 1))]
    return text[:m.start()] + text[m.end():]


def mutated_ssp(draw, members):
    """One archive: 1 to 3 mutations of the base package's ``members`` (``draw`` from st.data())."""
    members = [list(m) for m in members]
    for _ in range(draw(st.integers(1, 3))):
        where = draw(st.sampled_from(["members", "ssd", "ssd", "fmu_members", "fmu_md"]))
        names = [m[0] for m in members]
        if where == "members":
            members = _mutate_members(draw, members)
        elif where == "ssd" and SSD_NAME in names:
            m = members[names.index(SSD_NAME)]
            m[1] = _mutate_xml(draw, m[1].decode("utf-8", "replace")).encode("utf-8", "surrogatepass")
            m[2] = len(m[1])
        elif where in ("fmu_members", "fmu_md"):
            fmus = [m for m in members if m[0] in (PLANT, PD)]
            if not fmus:
                continue
            fmu = fmus[draw(st.integers(0, len(fmus) - 1))]
            try:
                inner = read_members(fmu[1])
            except zipfile.BadZipFile:
                continue
            if where == "fmu_members":
                inner = _mutate_members(draw, inner)
            else:
                md = next((x for x in inner if x[0] == "modelDescription.xml"), None)
                if md is None:
                    continue
                md[1] = _mutate_xml(draw, md[1].decode("utf-8", "replace")).encode("utf-8", "surrogatepass")
                md[2] = len(md[1])
            fmu[1] = write_zip(inner)
            fmu[2] = len(fmu[1])
    return write_zip(members)


def _check_one(data: bytes, i: int):
    path = WORK / f"m{i % 7}.ssp"
    path.write_bytes(data)
    if i % 4 == 0:  # the checks libcosim's path makes before libcosim sees the package
        try:
            _, tmp = _checked_ssp(path)
        except SimulationError as e:
            assert str(path) in str(e) and "\n" not in str(e), e
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    try:
        system = load_ssp(path)
    except SSPError as e:
        assert e.source == str(path), e.source
        assert e.problems, e
        for p in e.problems:
            assert "\n" not in p and LOCATION.match(p), p
        return "refused"
    system.close()
    return "loaded"


def test_fuzzed_ssp_archives_load_or_give_located_ssp_errors(base):
    outcomes = []
    before = set(extraction_root().iterdir())

    @settings(**SETTINGS)
    @given(st.data())
    def run(data):
        # the strategies draw small choices (printed on failure), the archive is built from them
        outcomes.append(_check_one(mutated_ssp(data.draw, base), len(outcomes)))

    run()
    print(f"{len(outcomes)} archives: {outcomes.count('refused')} refused, {outcomes.count('loaded')} loaded")
    assert len(outcomes) >= 500
    assert outcomes.count("refused") >= 300  # the mutations hit: most archives are refused...
    assert outcomes.count("loaded") >= 10  # ...and some survive them (an attribute set to a valid value)
    assert not CANARY.exists() and not (WORK.parent / "canary").exists()
    mine = f"ssp_{archive._owner_token(extraction_root())}_"  # other processes share the root
    assert not (extraction_root() / "canary").exists()
    left = {p for p in extraction_root().iterdir() if p.name.startswith(mine)} - before
    assert not left  # every extraction folder of a refused archive is removed


# ---------------------------------------------------------------- a foreign package: .ssv files, system bindings
FOREIGN_EXAMPLES = 160
FOREIGN_XML = ("SystemStructure.ssd", "resources/Spring.ssv", "resources/Root.ssv")


@pytest.fixture(scope="module")
def foreign_base(test_fmu):
    """The hand-written package of tests/test_ssp_foreign.py (its own names, a prefix, .ssv files on a component
    and on the system) as raw members."""
    from tests.test_ssp_foreign import ROOT_SSV, SPRING_SSV, SSD

    return [[SSD_NAME, SSD.encode(), len(SSD.encode()), REG],
            ["resources/VanDerPol.fmu", test_fmu("vanderpol").read_bytes(), 0, REG],
            ["resources/MassSpringDamper.fmu", test_fmu("msd").read_bytes(), 0, REG],
            ["resources/Spring.ssv", SPRING_SSV.encode(), len(SPRING_SSV), REG],
            ["resources/Root.ssv", ROOT_SSV.encode(), len(ROOT_SSV), REG]]


def mutated_foreign(draw, members):
    """1 to 3 mutations: of the members, of the SSD or of one of the two .ssv files (their XML and its values)."""
    members = [list(m) for m in members]
    for m in members:
        m[2] = len(m[1])
    for _ in range(draw(st.integers(1, 3))):
        where = draw(st.sampled_from(["members", "xml", "xml", "xml"]))
        if where == "members":
            members = _mutate_members(draw, members)
            continue
        names = [m[0] for m in members]
        present = [n for n in FOREIGN_XML if n in names]
        if not present:
            continue
        m = members[names.index(draw(st.sampled_from(present)))]
        m[1] = _mutate_xml(draw, m[1].decode("utf-8", "replace")).encode("utf-8", "surrogatepass")
        m[2] = len(m[1])
    return write_zip(members)


def test_fuzzed_foreign_packages_with_ssv_files_load_or_give_located_errors(foreign_base):
    outcomes = []
    before = set(extraction_root().iterdir())

    @settings(**{**SETTINGS, "max_examples": FOREIGN_EXAMPLES})
    @given(st.data())
    def run(data):
        outcomes.append(_check_one(mutated_foreign(data.draw, foreign_base), len(outcomes)))

    run()
    print(f"{len(outcomes)} foreign archives: {outcomes.count('refused')} refused, {outcomes.count('loaded')} loaded")
    assert len(outcomes) >= FOREIGN_EXAMPLES - 10
    assert outcomes.count("refused") >= FOREIGN_EXAMPLES // 3 and outcomes.count("loaded") >= 5
    assert not CANARY.exists()
    mine = f"ssp_{archive._owner_token(extraction_root())}_"
    left = {p for p in extraction_root().iterdir() if p.name.startswith(mine)} - before
    assert not left
