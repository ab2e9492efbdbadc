"""Fixtures of the Python tests: the FMU under test, unpacked once.

The FMU is the one at $DHN_FMU (./test.sh builds it and sets the variable);
without it, the session packs one with `target/release/dhn fmu`, which must
have been built (`cargo build --release`).
"""

import os
import pathlib
import subprocess

import pytest
from fmpy import extract, read_model_description

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory) -> str:
    env = os.environ.get("DHN_FMU")
    if env:
        if not os.path.isfile(env):
            pytest.fail(f"DHN_FMU={env} is not a file")
        return env
    dhn = REPO / "target" / "release" / "dhn"
    if not dhn.is_file():
        pytest.fail(f"{dhn} not found: run `cargo build --release` or set DHN_FMU")
    out = tmp_path_factory.mktemp("fmu") / "dhn_plant.fmu"
    subprocess.run([str(dhn), "fmu", "--out", str(out)], cwd=REPO, check=True)
    return str(out)


@pytest.fixture(scope="session")
def unzipdir(fmu_path, tmp_path_factory) -> str:
    return extract(fmu_path, unzipdir=str(tmp_path_factory.mktemp("unzipped")))


@pytest.fixture(scope="session")
def md(fmu_path):
    return read_model_description(fmu_path)


@pytest.fixture(scope="session")
def vr(md) -> dict:
    """Value reference by variable name."""
    return {v.name: v.valueReference for v in md.modelVariables}
