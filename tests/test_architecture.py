"""Imports point one way: geometry <- planning; mission <- link, sim; the CLI on top."""

from __future__ import annotations

import subprocess
import sys

import pytest


def modules_loaded_by(statement: str) -> set[str]:
    code = f"import sys; {statement}; print('\\n'.join(sorted(sys.modules)))"
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    return set(result.stdout.split())


@pytest.mark.parametrize("package", ["mavplan.geometry", "mavplan.planning"])
def test_algorithms_load_neither_pyproj_nor_pymavlink_nor_link_code(package):
    loaded = modules_loaded_by(f"import {package}")
    forbidden = {"pyproj", "pymavlink", "mavplan.link", "mavplan.mission", "mavplan.sim", "yaml"}
    assert not {m for m in loaded if m.split(".")[0] in {"pyproj", "pymavlink"} or m in forbidden}


def test_link_code_does_not_import_planning_or_geometry():
    loaded = modules_loaded_by("import mavplan.link")
    assert not {
        m
        for m in loaded
        if m.startswith(("mavplan.planning", "mavplan.geometry", "mavplan.pipeline"))
    }


def test_importing_the_package_loads_nothing_heavy():
    loaded = modules_loaded_by("import mavplan")
    assert not {m for m in loaded if m.split(".")[0] in {"numpy", "pyproj", "pymavlink", "mavsdk"}}
