"""Shared fixtures: FMUs are built once per test session into a temporary folder."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def plant_fmu(tmp_path_factory):
    """Path of the pythonfmu plant FMU, freshly built and validated for this session."""
    from fmu_plant.python_build import build_fmu

    return build_fmu(tmp_path_factory.mktemp("fmu") / "PlanarQuadrotor.fmu")


@pytest.fixture(scope="session")
def native_fmu(tmp_path_factory):
    """Path of the native (C) plant FMU, freshly built and validated for this session."""
    from fmu_plant.native_build import build_native_fmu

    return build_native_fmu(tmp_path_factory.mktemp("native") / "PlanarQuadrotorNative.fmu")


@pytest.fixture(scope="session")
def pd_fmu(tmp_path_factory):
    """Path of the PD controller FMU (pythonfmu), freshly built and validated for this session."""
    from controllers.fmu_build import build_pd_fmu

    return build_pd_fmu(tmp_path_factory.mktemp("pdfmu") / "PDController.fmu")


@pytest.fixture(scope="session")
def test_fmu(tmp_path_factory):
    """``test_fmu(model, fmi=2)``: the project's C test FMU ``model`` (tests/fmus/testmodels.py MODELS),
    FMI 2.0 or 3.0 Co-Simulation, built once per session."""
    from tests.fmus.testmodels import build_test_fmu

    built = {}

    def get(model: str, fmi: int = 2):
        if (model, fmi) not in built:
            built[model, fmi] = build_test_fmu(model, tmp_path_factory.mktemp(f"testfmu_{model}_{fmi}"), fmi)
        return built[model, fmi]

    return get
