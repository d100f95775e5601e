"""Tests of cfpd_foam.foam.transport: the fluid and gravity of a case, and their errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from cfpd_foam.foam.transport import read_gravity, read_transport
from cfpd_foam.settings_types import ConfigError

HEADER = "FoamFile { version 2.0; format ascii; class dictionary; object %s; }\n"


def write(case: Path, rel: str, body: str) -> Path:
    p = case / rel
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(HEADER % p.name + body)
    return p


@pytest.mark.parametrize("body, rho, nu", [
    ("nu [0 2 -1 0 0 0 0] 1e-06;", 1000.0, 1e-6),
    ("nu 1.5e-05;", 1000.0, 1.5e-5),
    ("nu nu [0 2 -1 0 0 0 0] 1e-06;", 1000.0, 1e-6),
    ("nu 1e-06;\nrho [1 -3 0 0 0 0 0] 998;", 998.0, 1e-6),
    ("rhoInf 1.2;\nnu 1.5e-05;", 1.2, 1.5e-5),
])
def test_read_transport(tmp_path, body, rho, nu):
    write(tmp_path, "constant/transportProperties", "transportModel Newtonian;\n" + body)
    r, mu, src = read_transport(tmp_path)
    assert r == rho and mu == pytest.approx(rho * nu)
    assert "transportProperties" in src
    if "rho" not in body:
        assert "assumed 1000" in src


def test_read_transport_physical_properties(tmp_path):
    write(tmp_path, "constant/physicalProperties", "viscosityModel constant;\nnu 2e-6;\n")
    assert read_transport(tmp_path)[:2] == (1000.0, pytest.approx(2e-3))


@pytest.mark.parametrize("body, words", [
    ("transportModel Newtonian;\n", "entry 'nu'"),
    ("nu -1e-6;\n", "positive number"),
    ("nu [1 -1 -1 0 0 0 0] 1e-3;\n", "dimensions"),
    ("transportModel CrossPowerLaw;\nnu 1e-6;\n", "Newtonian"),
    ("nu 1e-6;\nrho -3;\n", "entry 'rho'"),
])
def test_read_transport_errors(tmp_path, body, words):
    p = write(tmp_path, "constant/transportProperties", body)
    with pytest.raises(ConfigError) as e:
        read_transport(tmp_path)
    assert str(p) in str(e.value) and words in str(e.value)


def test_read_transport_missing_file(tmp_path):
    with pytest.raises(ConfigError) as e:
        read_transport(tmp_path)
    msg = str(e.value)
    assert "transportProperties: file not found" in msg and "fluid { rho 1000; mu 1e-3; }" in msg


def test_read_gravity(tmp_path):
    g, note = read_gravity(tmp_path)
    assert g == (0.0, 0.0, 0.0) and "no constant/g" in note
    write(tmp_path, "constant/g", "dimensions [0 1 -2 0 0 0 0];\nvalue (0 0 -9.81);\n")
    g, note = read_gravity(tmp_path)
    assert g == (0.0, 0.0, -9.81) and note == "gravity (0 0 -9.81) from constant/g"
    p = write(tmp_path, "constant/g", "value (0 -9.81);\n")
    with pytest.raises(ConfigError) as e:
        read_gravity(tmp_path)
    msg = str(e.value)
    assert msg.startswith(f"{p}: entry 'value': expected a vector (x y z) [m/s^2]")
    assert "gravity (0 0 -9.81);" in msg
