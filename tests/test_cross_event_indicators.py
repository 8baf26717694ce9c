"""Every native FMI 2.0 FMU declares numberOfEventIndicators="0" (fmipp and mosaik-fmi abort on a
description without it), and the number is the truth: the plant's Model Exchange instance gives 0 event
indicators and refuses another count."""

from __future__ import annotations

import ctypes
import shutil
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc)")


@pytest.fixture(scope="module")
def controller_fmus(tmp_path_factory):
    from controllers.native_build import build_native_pd_fmu
    from controllers.policy_fmu import export_policy_fmu

    d = tmp_path_factory.mktemp("ctl")
    return [build_native_pd_fmu(d / "PDControllerNative.fmu"),
            export_policy_fmu(ROOT / "results" / "ppo" / "robust" / "policy", d / "Policy.fmu")]


def _root(path):
    with zipfile.ZipFile(path) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


def test_every_native_fmi2_description_declares_zero_event_indicators(native_fmu, controller_fmus, test_fmu):
    from fmpy import read_model_description

    for path in [native_fmu, *controller_fmus, test_fmu("msd", 2)]:
        root = _root(path)
        assert root.get("fmiVersion") == "2.0"
        assert root.get("numberOfEventIndicators") == "0", path.name
        assert read_model_description(str(path)).numberOfEventIndicators == 0


def test_the_plant_model_exchange_instance_has_exactly_that_many(native_fmu, tmp_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model

    md = read_model_description(str(native_fmu))
    fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(str(native_fmu), str(tmp_path / "u")),
                    modelIdentifier=md.modelExchange.modelIdentifier, instanceName="me")
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        buf = (ctypes.c_double * 1)()
        raw = fmu._functions["fmi2GetEventIndicators"]  # the C function itself (status, no exception)
        assert raw(fmu.component, buf, md.numberOfEventIndicators) == 0
        assert raw(fmu.component, buf, 1) == 3  # fmi2Error: it has none
    finally:
        fmu.freeInstance()
