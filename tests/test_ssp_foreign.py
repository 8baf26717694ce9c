"""An SSP 1.0 package written by hand the way another tool writes one, run by ``quadcosim run-ssp``; and every
SSP construct that is not run refused by name.

The package couples the project's own C test FMUs (tests/fmus: VanDerPol and MassSpringDamper) under names of
its own (``Oscillator``, ``Spring``): ``Oscillator.x0 -> Spring.F``, ``Spring.x -> Oscillator.u``. Its values
come from three places, as SSP 1.0 allows: an inline binding with a ``prefix`` on ``Oscillator`` (holding a
value for another element, which the prefix leaves out), an ``.ssv`` file bound to ``Spring``, and an
``.ssv`` file bound on the ``ssd:System`` itself (``component.variable`` names; it overrides ``Spring``'s own
damping). The default experiment has no step (no OSP annotation), so ``--step`` is given.

The reference is the same two ODEs integrated here with the FMUs' RK4 (sub-steps of at most 1 ms, the same
operations in the same order), the inputs held over each communication step: the results must agree to
1e-12 (they are equal to the last bit on this machine; the tolerance allows a different libm).
"""

from __future__ import annotations

import json
import math
import re
import zipfile

import numpy as np
import pytest

from cosim.interop.engines import ENGINES
from cosim.interop.ssp_format import SSD_NAME, SSPError
from cosim.interop.ssp_load import load_ssp

H, STOP = 0.01, 2.0
N = round(STOP / H)
#: the values the package resolves to (component binding, prefix, .ssv, the system's .ssv overriding)
RESOLVED = {"Oscillator": {"mu": 0.7, "x0_init": 1.5, "x1_init": -0.5},
            "Spring": {"m": 0.5, "k": 4.0, "c": 0.3, "x_init": 0.25}}

NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')

SSD = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} name="CoupledOscillators" version="1.0" generationTool="HandWritten 0.1">
  <ssd:System name="Root">
    <ssd:ParameterBindings>
      <ssd:ParameterBinding source="resources/Root.ssv"/>
    </ssd:ParameterBindings>
    <ssd:Elements>
      <ssd:Component name="Oscillator" type="application/x-fmu-sharedlibrary" source="resources/VanDerPol.fmu"
                     implementation="CoSimulation">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x0" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="x1" kind="output"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="mu" kind="parameter"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding prefix="Oscillator.">
            <ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="tuning">
                <ssv:Parameters>
                  <ssv:Parameter name="Oscillator.mu"><ssv:Real value="0.7"/></ssv:Parameter>
                  <ssv:Parameter name="Oscillator.x0_init"><ssv:Real value="1.5"/></ssv:Parameter>
                  <ssv:Parameter name="Spring.k"><ssv:Real value="99"/></ssv:Parameter>
                </ssv:Parameters>
              </ssv:ParameterSet>
            </ssd:ParameterValues>
          </ssd:ParameterBinding>
        </ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="Spring" source="resources/MassSpringDamper.fmu">
        <ssd:Connectors>
          <ssd:Connector name="F" kind="input"><ssc:Real unit="N"/></ssd:Connector>
          <ssd:Connector name="x" kind="output"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="v" kind="output"><ssc:Real unit="m/s"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source="resources/Spring.ssv"/>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="Oscillator" startConnector="x0" endElement="Spring" endConnector="F"/>
      <ssd:Connection startElement="Spring" startConnector="x" endElement="Oscillator" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="{STOP}"/>
</ssd:SystemStructureDescription>
"""


def _ssv(name: str, values: dict) -> str:
    params = "\n".join(f'    <ssv:Parameter name="{k}"><ssv:Real value="{v!r}"/></ssv:Parameter>'
                       for k, v in values.items())
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet {NS} version="1.0" name="{name}">\n'
            f"  <ssv:Parameters>\n{params}\n  </ssv:Parameters>\n</ssv:ParameterSet>\n")


SPRING_SSV = _ssv("spring", {"m": 0.5, "k": 4.0, "c": 0.2})
ROOT_SSV = _ssv("root", {"Spring.c": 0.3, "Spring.x_init": 0.25, "Oscillator.x1_init": -0.5})


def _write(path, ssd: str = SSD, vdp=None, msd=None, root_ssv: str = ROOT_SSV):
    with zipfile.ZipFile(path, "w") as z:
        z.writestr(SSD_NAME, ssd)
        z.write(vdp, "resources/VanDerPol.fmu")
        z.write(msd, "resources/MassSpringDamper.fmu")
        z.writestr("resources/Spring.ssv", SPRING_SSV)
        z.writestr("resources/Root.ssv", root_ssv)
    return path


@pytest.fixture(scope="module")
def fmus(test_fmu):
    return test_fmu("vanderpol"), test_fmu("msd")


@pytest.fixture(scope="module")
def foreign_ssp(fmus, tmp_path_factory):
    return _write(tmp_path_factory.mktemp("foreign") / "coupled.ssp", vdp=fmus[0], msd=fmus[1])


def _rk4(f, x, h):
    n = max(1, math.ceil(h / 1e-3 * (1.0 - 1e-9)))
    hs = h / n
    h2, h6 = 0.5 * hs, hs / 6.0
    for _ in range(n):
        k1 = f(x)
        k2 = f([a + h2 * b for a, b in zip(x, k1)])
        k3 = f([a + h2 * b for a, b in zip(x, k2)])
        k4 = f([a + hs * b for a, b in zip(x, k3)])
        x = [a + h6 * (p + 2.0 * q + 2.0 * r + s) for a, p, q, r, s in zip(x, k1, k2, k3, k4)]
    return x


def reference(exchange: str, zero_first_inputs: bool = False) -> dict[str, np.ndarray]:
    """The coupled ODEs stepped here: rows after each step (t_1..t_N), Gauss-Seidel (Oscillator first, as the
    components are listed) or Jacobi; ``zero_first_inputs``: both inputs are 0 in the first step (fmpy)."""
    o, s = RESOLVED["Oscillator"], RESOLVED["Spring"]
    vdp, msd = [o["x0_init"], o["x1_init"]], [s["x_init"], 0.0]
    rows = []
    for k in range(N):
        u, force = msd[0], vdp[0]
        if zero_first_inputs and k == 0:
            u = force = 0.0
        vdp = _rk4(lambda x, u=u: [x[1], o["mu"] * (1.0 - x[0] * x[0]) * x[1] - x[0] + u], vdp, H)
        if exchange == "gauss-seidel":
            force = vdp[0]
        msd = _rk4(lambda x, f=force: [x[1], (f - s["k"] * x[0] - s["c"] * x[1]) / s["m"]], msd, H)
        rows.append((*vdp, *msd))
    a = np.array(rows)
    return {"Oscillator.x0": a[:, 0], "Spring.x": a[:, 2]}


def test_the_hand_written_package_resolves_every_binding(foreign_ssp):
    with load_ssp(foreign_ssp) as system:
        assert {c.name: c.parameters for c in system.components.values()} == RESOLVED
        assert system.system_bindings == {("Spring", "c"): 0.3, ("Spring", "x_init"): 0.25,
                                          ("Oscillator", "x1_init"): -0.5}
        assert system.step_size is None and system.stop_time == STOP


@pytest.mark.e2e
def test_run_ssp_runs_the_hand_written_package(foreign_ssp, tmp_path, capsys):
    """The command as a user types it: the final values equal the reference (Gauss-Seidel, the default)."""
    from cosim.result import Result
    from quadcosim.cli import main

    assert main(["run-ssp", str(foreign_ssp)]) == 2  # no step in the package: refused, naming what to give
    assert "no communication step" in capsys.readouterr().err
    assert main(["run-ssp", str(foreign_ssp), "--step", str(H), "--json", "--out", str(tmp_path / "run")]) == 0
    final = json.loads(capsys.readouterr().out)
    ref = reference("gauss-seidel")
    assert final["time"] == pytest.approx(STOP, abs=1e-12)
    assert abs(final["x0"] - ref["Oscillator.x0"][-1]) <= 1e-12 and abs(final["x"] - ref["Spring.x"][-1]) <= 1e-12
    saved = Result.load(tmp_path / "run")
    assert {"Oscillator.x0", "Oscillator.x1", "Spring.x"} <= set(saved.names)


@pytest.mark.parametrize("exchange", ["gauss-seidel", "jacobi"])
def test_the_master_equals_the_reference(foreign_ssp, exchange):
    with load_ssp(foreign_ssp) as system:
        res = ENGINES["master"].run(system, step_size=H, exchange=exchange)
    ref = reference(exchange)
    assert res.metadata["engine"] == "master" and res.metadata["exchange"] == exchange
    for key, values in ref.items():
        np.testing.assert_allclose(res[key][1:], values, rtol=0, atol=1e-12, err_msg=key)
    # the values were applied: with the FMUs' defaults (mu 1, x0 2, k 10, ...) the trajectory is far off
    assert abs(res["Oscillator.x0"][0] - 1.5) == 0.0 and abs(res["Spring.x"][0] - 0.25) == 0.0


def test_other_engines_run_the_hand_written_package(foreign_ssp):
    """libcosim (Jacobi) equals the reference to 1e-12. fmpy's simulate_ssp is Jacobi too, but it starts every
    connector at 0, so the first step runs with both inputs 0 instead of the other FMU's initial outputs (1.5
    and 0.25): it equals the reference with that first step. ecos applies no binding of the ssd:System element,
    so its engine refuses the package (naming why) instead of running it with other values."""
    with load_ssp(foreign_ssp) as system:
        lib = ENGINES["libcosim"].run(system, step_size=H)
        fm = ENGINES["fmpy"].run(system, step_size=H)
        with pytest.raises(SSPError, match="bound on the ssd:System element.*ecos applies no binding of the system"):
            ENGINES["ecos"].run(system, step_size=H)
    for res, ref in ((lib, reference("jacobi")), (fm, reference("jacobi", zero_first_inputs=True))):
        assert len(res.time) == N and res.time[0] == H and res.time[-1] == pytest.approx(STOP, abs=1e-12)
        for key, values in ref.items():
            np.testing.assert_allclose(res[key], values, rtol=0, atol=1e-12, err_msg=f"{res.metadata['engine']} {key}")


# ---------------------------------------------------------------- what is not run is refused by name
def _edit(old: str, new: str) -> str:
    assert old in SSD
    return SSD.replace(old, new, 1)


CONNECTION = '<ssd:Connection startElement="Oscillator" startConnector="x0" endElement="Spring" endConnector="F"/>'
UNSUPPORTED = {
    "ssd:ParameterMapping": (_edit('<ssd:ParameterBinding source="resources/Spring.ssv"/>',
                                   '<ssd:ParameterBinding source="resources/Spring.ssv"><ssd:ParameterMapping '
                                   'source="resources/map.ssm"/></ssd:ParameterBinding>'),
                             r"component 'Spring': ssd:ParameterBinding 1: ssd:ParameterMapping \(a \.ssm"),
    "nested ssd:System": (_edit("</ssd:Elements>", '<ssd:System name="Sub"><ssd:Elements/></ssd:System></ssd:Elements>'),
                          r"element 'Sub': a nested ssd:System is not supported"),
    "nested SSP component": (_edit('<ssd:Component name="Spring" source',
                                   '<ssd:Component name="Spring" type="application/x-ssp-package" source'),
                             r"component 'Spring': type 'application/x-ssp-package' is not supported \(a nested SSP"),
    "ssd:SignalDictionaries": (_edit("<ssd:Connections>", "<ssd:SignalDictionaries/><ssd:Connections>"),
                               r"SystemStructure.ssd: ssd:System 'Root': ssd:SignalDictionaries are not supported"),
    "ssd:SignalDictionaryReference": (_edit("</ssd:Elements>", '<ssd:SignalDictionaryReference name="sd" '
                                            'dictionary="d"/></ssd:Elements>'),
                                      r"element 'sd': ssd:SignalDictionaryReference is not supported"),
    "system connectors": (_edit("<ssd:Elements>", '<ssd:Connectors><ssd:Connector name="y" kind="output">'
                                '<ssc:Real/></ssd:Connector></ssd:Connectors><ssd:Elements>'),
                          r"ssd:System 'Root': connectors of the system itself \('y'\) are not supported"),
    "connection to the system": (_edit(CONNECTION, CONNECTION + '<ssd:Connection startConnector="y" '
                                       'endElement="Spring" endConnector="F"/>'),
                                 r"connection 2 \(\(system\).y -> Spring.F\): the start is a connector of the system"),
    "ssc:LinearTransformation": (_edit(CONNECTION, CONNECTION.replace(
        "/>", '><ssc:LinearTransformation factor="2" offset="0"/></ssd:Connection>')),
        r"connection 1 \(Oscillator.x0 -> Spring.F\): ssc:LinearTransformation is not supported"),
    "ModelExchange": (_edit('implementation="CoSimulation"', 'implementation="ModelExchange"'),
                      r"component 'Oscillator': implementation 'ModelExchange' is not supported"),
    "ssv:Enumeration": (_edit('<ssv:Real value="0.7"/>', '<ssv:Enumeration value="fast"/>'),
                        r"component 'Oscillator': ssd:ParameterBinding 1: parameter 'Oscillator.mu': ssv:Enumeration "
                        r"values are not supported"),
    "ssc:Binary connector": (_edit('<ssd:Connector name="v" kind="output"><ssc:Real unit="m/s"/>',
                                   '<ssd:Connector name="v" kind="output"><ssc:Binary/>'),
                             r"component 'Spring': connector 'v': ssc:Binary connectors are not supported"),
    "other binding type": (_edit('<ssd:ParameterBinding source="resources/Spring.ssv"/>',
                                 '<ssd:ParameterBinding type="application/x-other" source="resources/Spring.ssv"/>'),
                           r"component 'Spring': ssd:ParameterBinding 1: type 'application/x-other' is not supported"),
    "sourceBase component": (_edit('<ssd:ParameterBinding source="resources/Spring.ssv"/>',
                                   '<ssd:ParameterBinding sourceBase="component" source="resources/Spring.ssv"/>'),
                             r"component 'Spring': ssd:ParameterBinding 1: sourceBase 'component' is not supported"),
    ".ssv outside the package": (_edit('source="resources/Spring.ssv"', 'source="../Spring.ssv"'),
                                 r"component 'Spring': ssd:ParameterBinding 1 \(source '../Spring.ssv'\): leaves the "
                                 "SSP's folder"),
    "system binding to nothing": (None, r"SystemStructure.ssd: ssd:System: ssd:ParameterBinding 1 \(source "
                                        r"'resources/Root.ssv'\): parameter 'Nobody.k' names no component's variable"),
}


@pytest.mark.parametrize("construct", list(UNSUPPORTED))
def test_every_unsupported_construct_is_refused_by_name(construct, fmus, tmp_path):
    ssd, message = UNSUPPORTED[construct]
    root_ssv = ROOT_SSV
    if ssd is None:  # the system's .ssv names a component that does not exist
        ssd, root_ssv = SSD, _ssv("root", {"Nobody.k": 1.0})
    path = _write(tmp_path / "bad.ssp", ssd, *fmus, root_ssv=root_ssv)
    with pytest.raises(SSPError) as info:
        load_ssp(path)
    assert any(re.search(message, p) for p in info.value.problems), info.value.problems
    assert str(path) in str(info.value)  # the file is named


def test_a_unit_mismatch_names_both_ends(fmus, tmp_path):
    """Spring.x (m) into a second spring's force F (N): refused with both ends and both units."""
    ssd = SSD.replace("</ssd:Elements>", '''<ssd:Component name="Spring2" source="resources/MassSpringDamper.fmu">
        <ssd:Connectors><ssd:Connector name="F" kind="input"><ssc:Real/></ssd:Connector></ssd:Connectors>
      </ssd:Component></ssd:Elements>''').replace(CONNECTION, CONNECTION + '<ssd:Connection startElement="Spring" '
                                                  'startConnector="x" endElement="Spring2" endConnector="F"/>')
    with pytest.raises(SSPError, match=r"connection 2 \(Spring.x -> Spring2.F\): the units differ: Spring.x is in 'm', "
                                       r"Spring2.F in 'N'"):
        load_ssp(_write(tmp_path / "units.ssp", ssd, *fmus))
