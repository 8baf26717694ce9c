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
