"""Multi-platform native FMUs (docs/decisions.md, "Native FMUs for other platforms"): one FMU with a binary per platform, each binary exporting exactly
the FMI functions of its version, reproducible bytes, and the Windows and arm64 Linux binaries run here
(wine, qemu-user) by C hosts written below, from the FMU's own folder layout, to the Linux x86_64 result.

Needs the ``cross`` extra (ziglang), lief, and for the runs wine and qemu-aarch64 with the arm64 libc
(scripts/ci_setup.sh installs them); each test skips with the reason when one is absent.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fmikit.cross import ALL, MACHO_LINKER_SYMBOLS, TARGETS, exported_functions, fmi_function_names, folder
from fmu_plant.native_build import NATIVE_DIR, fmi_include_dir

pytestmark = [
    pytest.mark.e2e,
    pytest.mark.skipif(importlib.util.find_spec("ziglang") is None,
                       reason="the 'cross' extra (ziglang) is not installed"),
    pytest.mark.skipif(importlib.util.find_spec("lief") is None, reason="lief (dev extra) is not installed"),
]
WINE = shutil.which("wine64") or shutil.which("wine")
QEMU = shutil.which("qemu-aarch64")
ARM_ROOT = Path("/usr/aarch64-linux-gnu")
needs_wine = pytest.mark.skipif(WINE is None, reason="wine is not installed (apt-get install wine64)")
needs_qemu = pytest.mark.skipif(QEMU is None or not (ARM_ROOT / "lib").is_dir(),
                                reason="qemu-aarch64 or the arm64 libc is not installed "
                                       "(apt-get install qemu-user libc6-arm64-cross)")
N, H = 10_000, 1e-3  # 10 s at 1 ms

# ------------------------------------------------------------------------------------------- C hosts
#: an FMI 2.0 co-simulation host: the plant open loop (inputs held), or closed loop with a controller FMU
#: (controller first, as the project's master). The binary is found in the FMU's own folder layout.
HOST2 = r"""
#include <string.h>
#include "fmi2_host.h"

#if defined(_WIN32)
#define FOLDER "win64"
#define SUFFIX ".dll"
#elif defined(__aarch64__)
#define FOLDER "aarch64-linux"
#define SUFFIX ".so"
#else
#define FOLDER "linux64"
#define SUFFIX ".so"
#endif
#define MAXV 16

typedef struct {
    fmi2Component c;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
} fmu;

static fmi2CallbackFunctions cb = {qh_logger, calloc, free, NULL, NULL};

static void load(fmu *f, const char *dir, const char *id, const char *guid) {
    char path[4096];
    qh_lib lib;
    fmi2InstantiateTYPE *inst;
    snprintf(path, sizeof path, "%s/binaries/" FOLDER "/%s" SUFFIX, dir, id);
    lib = qh_load(path);
    inst = (fmi2InstantiateTYPE *)qh_need(lib, "fmi2Instantiate");
    f->setup = (fmi2SetupExperimentTYPE *)qh_need(lib, "fmi2SetupExperiment");
    f->enter = (fmi2EnterInitializationModeTYPE *)qh_need(lib, "fmi2EnterInitializationMode");
    f->exit_init = (fmi2ExitInitializationModeTYPE *)qh_need(lib, "fmi2ExitInitializationMode");
    f->set_real = (fmi2SetRealTYPE *)qh_need(lib, "fmi2SetReal");
    f->get_real = (fmi2GetRealTYPE *)qh_need(lib, "fmi2GetReal");
    f->do_step = (fmi2DoStepTYPE *)qh_need(lib, "fmi2DoStep");
    f->c = inst(id, fmi2CoSimulation, guid, "", &cb, fmi2False, fmi2False);
    if (!f->c) { fprintf(stderr, "fmi2Instantiate of %s failed\n", path); exit(5); }
}

static size_t csv(const char *text, double *v) {
    size_t n = 0;
    char *end;
    while (*text && n < MAXV) {
        v[n++] = strtod(text, &end);
        if (*end != ',') break;
        text = end + 1;
    }
    return n;
}

static size_t vrs(const char *text, fmi2ValueReference *vr) {
    double v[MAXV];
    size_t i, n = csv(text, v);
    for (i = 0; i < n; i++) vr[i] = (fmi2ValueReference)v[i];
    return n;
}

static void init(fmu *f) {
    if (f->setup(f->c, fmi2False, 0.0, 0.0, fmi2False, 0.0) || f->enter(f->c) || f->exit_init(f->c)) {
        fprintf(stderr, "initialization failed\n");
        exit(6);
    }
}

/* host2 N H PLANT_DIR ID GUID U_VRS Y_VRS U_VALUES [CTRL_DIR ID GUID IN_VRS OUT_VRS SET_VRS SET_VALUES] */
int main(int argc, char **argv) {
    fmu p, k;
    fmi2ValueReference u_vr[MAXV], y_vr[MAXV], in_vr[MAXV], out_vr[MAXV], set_vr[MAXV];
    double u[MAXV], y[MAXV], set[MAXV], h = strtod(argv[2], NULL);
    long n = atol(argv[1]), i;
    size_t nu, ny, j, nset;
    int closed = argc == 16;
    if (argc != 9 && !closed) { fprintf(stderr, "bad arguments\n"); return 2; }
    load(&p, argv[3], argv[4], argv[5]);
    nu = vrs(argv[6], u_vr);
    ny = vrs(argv[7], y_vr);
    csv(argv[8], u);
    if (closed) {
        load(&k, argv[9], argv[10], argv[11]);
        vrs(argv[12], in_vr);
        vrs(argv[13], out_vr);
        nset = vrs(argv[14], set_vr);
        csv(argv[15], set);
        if (k.set_real(k.c, set_vr, nset, set) != fmi2OK) return 7;
        init(&k);
    }
    init(&p);
    for (i = 0; i < n; i++) {
        double t = (double)i * h;
        if (closed) {
            if (p.get_real(p.c, y_vr, ny, y) || k.set_real(k.c, in_vr, ny, y) || k.do_step(k.c, t, h, fmi2True) ||
                k.get_real(k.c, out_vr, nu, u)) { fprintf(stderr, "controller step %ld failed\n", i); return 8; }
        }
        if (p.set_real(p.c, u_vr, nu, u) || p.do_step(p.c, t, h, fmi2True)) {
            fprintf(stderr, "plant step %ld failed\n", i);
            return 9;
        }
    }
    if (p.get_real(p.c, y_vr, ny, y)) return 10;
    for (j = 0; j < ny; j++) printf("%.17g\n", y[j]);
    return 0;
}
"""

#: an FMI 3.0 co-simulation host: the plant open loop with its inputs held
HOST3 = r"""
#include <stdio.h>
#include <stdlib.h>
#include "fmi3FunctionTypes.h"
#include "host_loader.h"

#if defined(_WIN32)
#define FOLDER "x86_64-windows"
#define SUFFIX ".dll"
#elif defined(__aarch64__)
#define FOLDER "aarch64-linux"
#define SUFFIX ".so"
#else
#define FOLDER "x86_64-linux"
#define SUFFIX ".so"
#endif

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env;
    fprintf(stderr, "[%d %s] %s\n", (int)status, category, message);
}

static size_t csv(const char *text, double *v) {
    size_t n = 0;
    char *end;
    while (*text && n < 16) {
        v[n++] = strtod(text, &end);
        if (*end != ',') break;
        text = end + 1;
    }
    return n;
}

/* host3 N H DIR ID TOKEN U_VRS Y_VRS U_VALUES */
int main(int argc, char **argv) {
    char path[4096];
    double d[16], u[16], y[16], h, last;
    fmi3ValueReference u_vr[16], y_vr[16];
    fmi3Boolean ev, term, early;
    size_t nu, ny, j;
    long n, i;
    qh_lib lib;
    fmi3Instance c;
    if (argc != 9) { fprintf(stderr, "bad arguments\n"); return 2; }
    n = atol(argv[1]);
    h = strtod(argv[2], NULL);
    snprintf(path, sizeof path, "%s/binaries/" FOLDER "/%s" SUFFIX, argv[3], argv[4]);
    lib = qh_load(path);
    nu = csv(argv[6], d);
    for (j = 0; j < nu; j++) u_vr[j] = (fmi3ValueReference)d[j];
    ny = csv(argv[7], d);
    for (j = 0; j < ny; j++) y_vr[j] = (fmi3ValueReference)d[j];
    csv(argv[8], u);
    c = ((fmi3InstantiateCoSimulationTYPE *)qh_need(lib, "fmi3InstantiateCoSimulation"))(
        argv[4], argv[5], "", fmi3False, fmi3False, fmi3False, fmi3False, NULL, 0, NULL, logger, NULL);
    if (!c) { fprintf(stderr, "instantiation failed\n"); return 5; }
    if (((fmi3EnterInitializationModeTYPE *)qh_need(lib, "fmi3EnterInitializationMode"))(
            c, fmi3False, 0.0, 0.0, fmi3False, 0.0) ||
        ((fmi3ExitInitializationModeTYPE *)qh_need(lib, "fmi3ExitInitializationMode"))(c)) return 6;
    for (i = 0; i < n; i++) {
        if (((fmi3SetFloat64TYPE *)qh_need(lib, "fmi3SetFloat64"))(c, u_vr, nu, u, nu) ||
            ((fmi3DoStepTYPE *)qh_need(lib, "fmi3DoStep"))(c, (double)i * h, h, fmi3True, &ev, &term, &early,
                                                           &last)) {
            fprintf(stderr, "step %ld failed\n", i);
            return 9;
        }
    }
    if (((fmi3GetFloat64TYPE *)qh_need(lib, "fmi3GetFloat64"))(c, y_vr, ny, y, ny)) return 10;
    for (j = 0; j < ny; j++) printf("%.17g\n", y[j]);
    return 0;
}
"""

STATE = ("x", "y", "phi", "vx", "vy", "omega")
HOVER = {"u1": 0.18 * 9.8 + 0.01, "u2": 2e-5}  # open loop: a little above hover thrust, a small moment


def _zig():
    return [sys.executable, "-m", "ziglang", "cc"]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """The plant (FMI 2.0 and 3.0) and the PD FMU with every platform's binary."""
    from controllers.native_build import build_native_pd_fmu
    from fmu_plant.native_build import build_native_fmu
    from fmu_plant.native_fmi3 import build_native_fmi3_fmu

    d = tmp_path_factory.mktemp("cross")
    return {"plant2": build_native_fmu(d / "PlanarQuadrotorNative.fmu", platforms=ALL),
            "plant3": build_native_fmi3_fmu(d / "PlanarQuadrotorNative3.fmu", platforms=ALL),
            "pd": build_native_pd_fmu(d / "PDControllerNative.fmu", platforms=ALL)}


def _fmi(path) -> int:
    from fmpy import read_model_description

    return int(read_model_description(str(path)).fmiVersion[0])


def test_one_binary_per_platform_in_the_folders_of_each_fmi_version(fmus):
    expected = {2: {"binaries/linux64/", "binaries/win64/", "binaries/darwin64/", "binaries/aarch64-linux/"},
                3: {"binaries/x86_64-linux/", "binaries/x86_64-windows/", "binaries/x86_64-darwin/",
                    "binaries/aarch64-linux/", "binaries/aarch64-darwin/"}}
    for path in fmus.values():
        with zipfile.ZipFile(path) as z:
            bins = [n for n in z.namelist() if n.startswith("binaries/")]
        assert {n.rsplit("/", 1)[0] + "/" for n in bins} == expected[_fmi(path)], path.name
        assert len(bins) == len(expected[_fmi(path)])


def test_fmpy_validates_every_multi_platform_fmu(fmus):
    from fmpy.validation import validate_fmu

    for path in fmus.values():
        assert validate_fmu(str(path)) == [], path.name


def test_exports_are_exactly_the_fmi_functions_of_the_version_on_every_binary(fmus, tmp_path):
    """ELF, PE and Mach-O (universal: both slices) read with lief: nothing but the version's FMI functions (and
    in a Mach-O dylib the two symbols the linker defines in every dylib), each binary of the architecture its
    folder names."""
    for path in fmus.values():
        fmi = _fmi(path)
        want = fmi_function_names(fmi)
        assert len(want) == (44 if fmi == 2 else 75)  # every function the headers declare
        with zipfile.ZipFile(path) as z:
            for name in (n for n in z.namelist() if n.startswith("binaries/")):
                f = tmp_path / name.replace("/", "_")
                f.write_bytes(z.read(name))
                exports = exported_functions(f)
                dirname = name.split("/")[1]
                archs = {TARGETS[p].arch for p in ALL if folder(p, fmi) == dirname}
                assert set(exports) == archs, name
                linker = MACHO_LINKER_SYMBOLS if name.endswith(".dylib") else set()
                for arch, names in exports.items():
                    assert names == want | linker, (name, arch, sorted(names ^ (want | linker))[:5])


def test_macos_binaries_are_mach_o_of_their_architecture(fmus, tmp_path):
    import lief

    with zipfile.ZipFile(fmus["plant3"]) as z:
        for arch, cpu in (("x86_64", lief.MachO.Header.CPU_TYPE.X86_64),
                          ("aarch64", lief.MachO.Header.CPU_TYPE.ARM64)):
            f = tmp_path / f"{arch}.dylib"
            f.write_bytes(z.read(f"binaries/{arch}-darwin/PlanarQuadrotorNative3.dylib"))
            fat = lief.MachO.parse(str(f))
            assert [b.header.cpu_type for b in fat] == [cpu]
            assert fat.at(0).header.file_type == lief.MachO.Header.FILE_TYPE.DYLIB


def test_two_builds_give_the_same_bytes(fmus, tmp_path):
    """No time stamp, build id or path inside any binary: the FMU is byte-identical when built again."""
    from fmu_plant.native_build import build_native_fmu

    again = build_native_fmu(tmp_path / "again.fmu", platforms=ALL)
    with zipfile.ZipFile(fmus["plant2"]) as a, zipfile.ZipFile(again) as b:
        for name in a.namelist():
            assert a.read(name) == b.read(name), name
    assert fmus["plant2"].read_bytes() == again.read_bytes()


def test_sources_stay_complete(fmus):
    """FMI 3.0: buildDescription.xml; FMI 2.0: SourceFiles; every listed file and header is in sources/."""
    import xml.etree.ElementTree as ET

    for path in fmus.values():
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            md = ET.fromstring(z.read("modelDescription.xml"))
            listed = [f.get("name") for f in md.iter("File")] or \
                [f.get("name") for f in ET.fromstring(z.read("sources/buildDescription.xml")).iter("SourceFile")]
            assert listed and all(f"sources/{n}" in names for n in listed), path.name
            assert "sources/qc_model.h" in names


# ------------------------------------------------------------------------------------------- running
def _unzip(fmu: Path, into: Path) -> Path:
    d = into / fmu.stem
    if not d.exists():
        with zipfile.ZipFile(fmu) as z:
            z.extractall(d)
    return d


def _compile_host(source: str, target: str | None, out: Path) -> Path:
    """Compile a host: the host cc for this machine; zig for ``target`` with the FMUs' own flags (but -shared),
    so that zig reuses the libc it built for them."""
    from fmikit.cross import compile_flags
    from fmu_plant.native_build import CFLAGS

    src = out.with_suffix(".c")
    src.write_text(source)
    if target is None:
        cmd = ["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror"]
    else:
        platform = next(p for p, t in TARGETS.items() if t.zig == target)
        cmd = [*_zig(), "-target", target, *(f for f in compile_flags(platform, CFLAGS) if f != "-shared")]
    libs = ["-ldl"] if target is None or "linux" in target else []
    cmd += ["-D_POSIX_C_SOURCE=200809L", "-I", str(fmi_include_dir()), "-I", str(NATIVE_DIR), "-o", str(out),
            str(src), *libs]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    """``hosts(source, target)``: the C host ``source`` compiled for ``target`` once per module (two tests run
    each Windows and arm64 host)."""
    work, built = tmp_path_factory.mktemp("hosts"), {}

    def get(source: str, target: str) -> Path:
        if (source, target) not in built:
            name = f"host{len(built)}" + (".exe" if "windows" in target else "")
            built[source, target] = _compile_host(source, target, work / name)
        return built[source, target]

    return get


@pytest.fixture(scope="module")
def wine(tmp_path_factory):
    """The environment of one wine prefix for the module, under one wineserver kept running (``-p``) so that
    each ``wine`` run neither waits for a server to start nor for its idle exit, which holds the output pipes
    of the run that started it for 3 s. The prefix is made once (``wineboot -i``, its first start: tens of
    seconds), without Mono and Gecko (``WINEDLLOVERRIDES``: a console host needs neither)."""
    prefix = tmp_path_factory.mktemp("wineprefix")
    env = {**os.environ, "WINEPREFIX": str(prefix), "WINEDEBUG": "-all", "WINEDLLOVERRIDES": "mscoree,mshtml="}
    quiet = dict(env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    server = shutil.which("wineserver") or str(Path(WINE).with_name("wineserver"))
    subprocess.run([server, "-p"], timeout=60, check=True, **quiet)
    try:
        subprocess.run([WINE, "wineboot", "-i"], timeout=900, check=True, **quiet)
        yield env
    finally:
        subprocess.run([server, "-k"], timeout=60, **quiet)


def _vr(path) -> dict[str, int]:
    from fmpy import read_model_description

    return {v.name: v.valueReference for v in read_model_description(str(path)).modelVariables}


def _token(path) -> str:
    from fmpy import read_model_description

    md = read_model_description(str(path))
    return md.guid if md.fmiVersion == "2.0" else md.instantiationToken


def _args(fmus, which: str, work: Path, mode: str, dir_of) -> list[str]:
    """The host's arguments: the plant open loop (``mode`` open) or with the PD FMU (closed, step_xy: to
    (1, 1) with the paper's gains)."""
    plant = fmus[which]
    vr = _vr(plant)
    ident = "PlanarQuadrotorNative" + ("3" if which == "plant3" else "")
    args = [str(N), repr(H), dir_of(_unzip(plant, work)), ident, _token(plant),
            f"{vr['u1']},{vr['u2']}", ",".join(str(vr[s]) for s in STATE), f"{HOVER['u1']!r},{HOVER['u2']!r}"]
    if mode == "closed":
        pd = fmus["pd"]
        cv = _vr(pd)
        args += [dir_of(_unzip(pd, work)), "PDControllerNative", _token(pd), ",".join(str(cv[s]) for s in STATE),
                 f"{cv['u1']},{cv['u2']}", f"{cv['x_des']},{cv['y_des']}", "1.0,1.0"]
    return args


def _final(proc) -> list[float]:
    assert proc.returncode == 0, proc.stderr[-2000:]
    values = [float(v) for v in proc.stdout.split()]
    assert len(values) == 6
    return values


@pytest.fixture(scope="module")
def reference(fmus, tmp_path_factory):
    """Final states on this machine (x86_64 Linux, the linux64 binaries built with the host cc)."""
    work = tmp_path_factory.mktemp("ref")
    h2, h3 = _compile_host(HOST2, None, work / "host2"), _compile_host(HOST3, None, work / "host3")
    out = {}
    for key, host, which, mode in (("2open", h2, "plant2", "open"), ("2closed", h2, "plant2", "closed"),
                                   ("3open", h3, "plant3", "open")):
        out[key] = _final(subprocess.run([str(host), *_args(fmus, which, work, mode, str)], capture_output=True,
                                         text=True, timeout=300))
    # the closed loop reached the step's target; open loop, the moment tipped the quadrotor over (it falls)
    assert abs(out["2closed"][0] - 1.0) < 0.05 and abs(out["2closed"][1] - 1.0) < 0.05
    assert abs(out["2open"][2]) > 1.0 and out["2open"][1] < -10.0
    assert out["3open"] == out["2open"]  # one C model: FMI 2.0 and 3.0 bit for bit
    return out


def _compare(got: list[float], want: list[float], what: str) -> None:
    """Equal to 1e-12 (absolute, the state is O(1)); the test output says how far from bit-equal it is."""
    worst = max(abs(a - b) for a, b in zip(got, want))
    print(f"{what}: max |difference| to the x86_64 Linux run {worst:.3g} ({'bit-equal' if got == want else 'not bit-equal'})")
    assert worst <= 1e-12, (what, got, want)


@needs_wine
@pytest.mark.parametrize("key", ["2open", "2closed", "3open"])
def test_windows_binaries_under_wine_equal_the_linux_run(fmus, reference, hosts, wine, tmp_path, key):
    source, which, mode = {"2open": (HOST2, "plant2", "open"), "2closed": (HOST2, "plant2", "closed"),
                           "3open": (HOST3, "plant3", "open")}[key]
    host = hosts(source, "x86_64-windows-gnu")

    def windows_path(p: Path) -> str:
        return "Z:" + str(p).replace("/", "\\")

    proc = subprocess.run([WINE, str(host), *_args(fmus, which, tmp_path, mode, windows_path)], capture_output=True,
                          text=True, env=wine, timeout=900)
    _compare(_final(proc), reference[key], f"win64 {key}")


@needs_qemu
@pytest.mark.parametrize("key", ["2open", "2closed", "3open"])
def test_arm64_linux_binaries_under_qemu_equal_the_linux_run(fmus, reference, hosts, tmp_path, key):
    source, which, mode = {"2open": (HOST2, "plant2", "open"), "2closed": (HOST2, "plant2", "closed"),
                           "3open": (HOST3, "plant3", "open")}[key]
    host = hosts(source, "aarch64-linux-gnu")
    proc = subprocess.run([QEMU, "-L", str(ARM_ROOT), str(host), *_args(fmus, which, tmp_path, mode, str)],
                          capture_output=True, text=True, timeout=900)
    _compare(_final(proc), reference[key], f"aarch64-linux {key}")


def test_an_unknown_platform_and_a_missing_extra_are_one_line(monkeypatch):
    from fmikit import cross
    from fmikit.errors import FMUBuildError

    with pytest.raises(FMUBuildError, match=r"--platforms: unknown platform 'sparc64'; choose from linux64"):
        cross.parse_platforms("linux64,sparc64")
    assert cross.parse_platforms("all") == ALL
    assert cross.parse_platforms("win64,linux64") == ("linux64", "win64")
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None)
    with pytest.raises(FMUBuildError, match=r"needs the 'cross' extra: pip install 'quadcosim\[cross\]'"):
        cross.zig_command()
