"""Tests of cfpd_foam.config: defaults, overrides, error messages, distributions, patches."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.special import ndtr

from cfpd_foam import config as C
from cfpd_foam.config import ConfigError, Distribution, load_config

HEADER = "FoamFile { version 2.0; format ascii; class dictionary; object %s; }\n"


def write(case: Path, rel: str, body: str) -> Path:
    p = case / rel
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(HEADER % p.name + body)
    return p


@pytest.fixture
def case(tmp_path: Path) -> Path:
    """A case with v1912-style transportProperties and constant/g."""
    c = tmp_path / "case"
    write(c, "constant/transportProperties",
          "transportModel Newtonian;\nnu [0 2 -1 0 0 0 0] 1e-06;\n")
    write(c, "constant/g", "dimensions [0 1 -2 0 0 0 0];\nvalue (0 0 -9.81);\n")
    return c


def track(case: Path, body: str) -> Path:
    return write(case, C.TRACK_PROPERTIES, body)


def error(case: Path, body: str | None = None, overrides=None) -> str:
    if body is not None:
        track(case, body)
    with pytest.raises(ConfigError) as e:
        load_config(case, overrides)
    return str(e.value)


# --------------------------------------------------------------------------- defaults


def test_defaults_without_file(case):
    cfg = load_config(case)
    assert cfg.model == "inertial" and cfg.integrator == "auto"
    assert cfg.n_particles == 1000 and cfg.seed == 1
    assert cfg.delta_t == 1e-3 and cfg.end_time == 1.0
    assert cfg.write_interval == pytest.approx(0.01) and cfg.max_steps == 1_000_000
    assert cfg.time is None and cfg.name is None
    assert cfg.temperature == 293.15
    assert cfg.gravity == (0.0, 0.0, -9.81)
    assert cfg.faxen and cfg.rotation and cfg.brownian_torque
    assert cfg.injection == C.InjectionConfig()
    assert cfg.injection.type == "patch" and cfg.injection.patch == "inlet"
    assert cfg.injection.velocity == "fluid" and cfg.injection.time == 0.0
    assert cfg.particle.diameter == Distribution("fixed", value=1e-6)
    assert cfg.particle.density == Distribution("fixed", value=1000.0)
    assert cfg.fluid.rho == 1000.0 and cfg.fluid.mu == pytest.approx(1e-3)
    assert cfg.fluid.nu == pytest.approx(1e-6)
    assert cfg.patches == ()
    assert cfg.output == C.OutputConfig(True, True, True, 10000)
    assert cfg.source == "defaults"
    assert any("not found" in n for n in cfg.notes)
    assert any("1000" in n and "assumed" in n for n in cfg.notes)  # rho note
    assert cfg.n_steps == 1000 and cfg.write_every == 10


def test_example_parses_back_to_defaults(case):
    defaults = load_config(case)
    track(case, "")  # empty file: also defaults
    assert load_config(case) == defaults
    (case / C.TRACK_PROPERTIES).write_text(C.EXAMPLE_TRACK_PROPERTIES)
    cfg = load_config(case)
    assert cfg == defaults
    assert cfg.source.endswith("trackProperties")


def test_example_mentions_every_entry():
    for e in C.SCHEMA:
        leaf = e.key.rsplit(".", 1)[-1]
        assert leaf in C.EXAMPLE_TRACK_PROPERTIES, e.key


def test_schema_table_lists_everything():
    text = C.format_schema()
    md = C.format_schema(markdown=True)
    for e in C.SCHEMA:
        assert e.key in text and f"`{e.key}`" in md
    assert md.splitlines()[0].startswith("| entry |")
    assert all(line.count("|") == 5 for line in md.splitlines())  # no stray '|' in cells


def test_write_interval_default_not_below_delta_t(case):
    cfg = load_config(case, {"deltaT": 1e-2, "endTime": 0.5})
    assert cfg.write_interval == 1e-2
    assert load_config(case, {"endTime": 2}).write_interval == pytest.approx(0.02)


def test_end_time_counts_from_injection(case):
    cfg = load_config(case, {"injection.time": 0.5, "endTime": 1.5})
    assert cfg.n_steps == 1000 and cfg.write_interval == pytest.approx(0.01)
    msg = error(case, overrides={"injection.time": 1.0})
    assert "'endTime'" in msg and "'injection.time' + 'deltaT'" in msg


def test_full_file(case):
    (case / "pos.csv").write_text("x,y,z\n0,0,0\n")
    track(case, """
name        trial;
model       brownian;
integrator  exact;
nParticles  50;
seed        7;
deltaT      1e-4;
endTime     0.5;
writeInterval 1e-2;
maxSteps    10000;
time        100;
temperature 310;
gravity     (0 -9.81 0);
faxen       off;
rotation    no;
brownianTorque false;
injection { type file; file "pos.csv"; time 0.1; velocity zero; }
particle
{
    diameter { distribution logNormal; median 2e-6; sigma 0.4; min 1e-7; max 1e-5; }
    density  { distribution uniform; min 900; max 1100; }
}
fluid { rho 998; mu 1.002e-3; }
patches { wall { type rebound; e 0.5; et 0.9; } "out.*" { type escape; } }
output { tracks false; positions false; hdf5 true; maxTrackParticles 5; }
""")
    cfg = load_config(case)
    assert (cfg.name, cfg.model, cfg.integrator) == ("trial", "brownian", "exact")
    assert (cfg.n_particles, cfg.seed, cfg.delta_t, cfg.end_time) == (50, 7, 1e-4, 0.5)
    assert (cfg.write_interval, cfg.max_steps, cfg.time, cfg.temperature) == (
        1e-2, 10000, 100.0, 310.0)
    assert cfg.gravity == (0.0, -9.81, 0.0)
    assert not (cfg.faxen or cfg.rotation or cfg.brownian_torque)
    assert cfg.injection.type == "file" and cfg.injection.file == "pos.csv"
    assert cfg.injection.path == case / "pos.csv"
    assert cfg.injection.time == 0.1 and cfg.injection.velocity == "zero"
    assert cfg.particle.diameter == Distribution("logNormal", median=2e-6, sigma=0.4,
                                                 min=1e-7, max=1e-5)
    assert cfg.particle.density == Distribution("uniform", min=900.0, max=1100.0)
    assert (cfg.fluid.rho, cfg.fluid.mu) == (998.0, 1.002e-3)
    assert cfg.patches[0] == C.PatchRule("wall", False, C.PatchInteraction("rebound", 0.5, 0.9))
    assert cfg.patches[1] == C.PatchRule("out.*", True, C.PatchInteraction("escape"))
    assert cfg.output == C.OutputConfig(False, False, True, 5)
    json.dumps(C.config_as_dict(cfg))  # JSON-able


def test_box_injection(case):
    cfg = load_config(case, {"injection.type": "box", "injection.min": "(0 0 0)",
                             "injection.max": (1e-3, 2e-3, 3e-3)})
    assert cfg.injection.min == (0.0, 0.0, 0.0) and cfg.injection.max == (1e-3, 2e-3, 3e-3)


# --------------------------------------------------------------------------- overrides


def test_overrides_on_top_of_file(case):
    track(case, "deltaT 1e-3;\nparticle { diameter { distribution logNormal; median 1e-6; "
                "sigma 0.3; } }\n")
    cfg = load_config(case, {
        "deltaT": "1e-4",              # strings use OpenFOAM syntax
        "gravity": "(0 0 -1)",
        "faxen": "off",
        "nParticles": 20,              # Python values are taken as they are
        "particle.diameter.median": "2e-6",
        "particle.density": "{ distribution normal; mean 1000; std 10; }",
        "patches.wall.type": "deposit",
        "patches.side.*.type": "rebound",
        "name": "my_run",
    })
    assert cfg.delta_t == 1e-4 and cfg.gravity == (0.0, 0.0, -1.0) and not cfg.faxen
    assert cfg.n_particles == 20 and cfg.name == "my_run"
    assert cfg.particle.diameter.median == 2e-6 and cfg.particle.diameter.sigma == 0.3
    assert cfg.particle.density == Distribution("normal", mean=1000.0, std=10.0)
    assert {r.pattern for r in cfg.patches} == {"wall", "side.*"}


def test_override_errors_name_the_override(case):
    msg = error(case, overrides={"deltaT": "-1"})
    assert "command-line override deltaT='-1'" in msg and "'deltaT'" in msg
    assert "positive" in msg
    msg = error(case, overrides={"injection.tpye": "box"})
    assert "override" in msg and "injection.tpye" in msg and "did you mean 'type'" in msg
    msg = error(case, "particle { diameter 1e-6; }\n", {"particle.diameter.median": 1})
    assert "particle.diameter" in msg and "not a sub-dictionary" in msg


# --------------------------------------------------------------------------- errors


def test_unknown_entry_names_file_entry_and_valid_ones(case):
    msg = error(case, "detlaT 1e-3;\n")
    assert str(case / C.TRACK_PROPERTIES) in msg
    assert "unknown entry 'detlaT'" in msg and "did you mean 'deltaT'" in msg
    assert "deltaT" in msg and "endTime" in msg and "injection" in msg  # the valid ones
    msg = error(case, "injection { typ box; }\n")
    assert "injection.typ" in msg and "injection.type" in msg
    msg = error(case, "output { track true; }\n")
    assert "output.track" in msg and "output.tracks" in msg
    msg = error(case, "patches { wall { type deposit; en 1; } }\n")
    assert "patches.wall.en" in msg and "did you mean 'e'" in msg


@pytest.mark.parametrize("body, entry, words", [
    ("deltaT -1;", "deltaT", "positive number"),
    ("deltaT fast;", "deltaT", "positive number"),
    ("nParticles 2.5;", "nParticles", "integer"),
    ("nParticles 0;", "nParticles", "integer >= 1"),
    ("seed -1;", "seed", "integer >= 0"),
    ("model inertail;", "model", "tracer | inertial | brownian"),
    ("integrator rk4;", "integrator", "auto | exact | overdamped"),
    ("temperature 0;", "temperature", "positive"),
    ("gravity (0 -9.81);", "gravity", "vector (x y z)"),
    ("faxen 1;", "faxen", "true or false"),
    ("time last;", "time", "latestTime"),
    ("name \"a/b\";", "name", "folder name"),
    ("injection { type sphere; }", "injection.type", "patch | box | file"),
    ("injection { velocity still; }", "injection.velocity", "fluid | zero"),
    ("injection { time -1; }", "injection.time", ">= 0"),
    ("injection 3;", "injection", "sub-dictionary"),
    ("output { maxTrackParticles -1; }", "output.maxTrackParticles", "integer >= 0"),
    ("fluid { mu -1; }", "fluid.mu", "positive"),
    ("particle { diameter -1e-6; }", "particle.diameter", "positive number"),
    ("particle { diameter small; }", "particle.diameter", "sub-dictionary"),
    ("particle { diameter { median 1e-6; } }", "particle.diameter.distribution", "logNormal"),
    ("particle { diameter { distribution gamma; } }", "particle.diameter.distribution",
     "logNormal"),
    ("particle { diameter { distribution logNormal; median 1e-6; } }",
     "particle.diameter.sigma", "required"),
    ("particle { diameter { distribution logNormal; median 1e-6; sigma 0.3; mean 1; } }",
     "particle.diameter.mean", "no entry 'mean'"),
    ("particle { diameter { distribution logNormal; median 1e-6; sigma -0.3; } }",
     "particle.diameter.sigma", "positive"),
    ("particle { diameter { distribution uniform; min 2e-6; max 1e-6; } }",
     "particle.diameter.max", "min < max"),
    ("particle { diameter { distribution normal; mean 1e-6; std 1e-8; min 2e-6; } }",
     "particle.diameter.min", "almost none"),
    ("particle { density { distribution normal; mean 1000; std 0; } }",
     "particle.density.std", "positive"),
    ("patches { wall { type stick; } }", "patches.wall.type", "deposit | rebound | escape"),
    ("patches { wall { e 0.5; } }", "patches.wall.type", "required"),
    ("patches { wall { type rebound; e 1.5; } }", "patches.wall.e", "[0, 1]"),
    ("patches { wall { type rebound; et -2; } }", "patches.wall.et", "[-1, 1]"),
    ("patches { \"wal(l\" { type deposit; } }", "patches.wal(l", "regular expression"),
    ("patches { wall deposit; }", "patches.wall", "sub-dictionary"),
])
def test_error_messages_name_file_and_entry(case, body, entry, words):
    msg = error(case, body + "\n")
    assert str(case / C.TRACK_PROPERTIES) in msg, msg
    assert f"entry '{entry}'" in msg, msg
    assert words in msg, msg
    assert "Fix" in msg or "Remove" in msg, msg


def test_example_in_error_message(case):
    msg = error(case, "deltaT -1;\n")
    assert "Example: `deltaT 1e-3;`" in msg
    msg = error(case, "injection { type sphere; }\n")
    assert "`injection { type patch; }`" in msg


def test_cross_entry_errors(case):
    msg = error(case, "deltaT 1e-2; endTime 1e-3;\n")
    assert "'endTime'" in msg and "'deltaT'" in msg and "must be >=" in msg
    msg = error(case, "deltaT 1e-9;\n")
    assert "'maxSteps'" in msg and "1000000000 steps" in msg
    msg = error(case, "deltaT 1e-3; writeInterval 1e-4;\n")
    assert "'writeInterval'" in msg and "'deltaT'" in msg
    msg = error(case, "injection { type box; max (1 1 1); }\n")
    assert "entry 'injection.min'" in msg and "box" in msg
    msg = error(case, "injection { type box; min (0 0 0); max (1 0 1); }\n")
    assert "'injection.min'" in msg and "'injection.max'" in msg and "min < max" in msg
    msg = error(case, "injection { type file; file \"nowhere.csv\"; }\n")
    assert "entry 'injection.file'" in msg and "does not exist" in msg
    (case / "pos.vtk").write_text("")
    msg = error(case, "injection { type file; file \"pos.vtk\"; }\n")
    assert "entry 'injection.file'" in msg and ".npy" in msg


def test_syntax_errors(case):
    msg = error(case, "deltaT 1e-3\nendTime 1;\n")  # missing ';'
    assert "entry 'deltaT'" in msg and "';' at the end of this entry missing" in msg
    msg = error(case, "injection { type box;\n")
    assert str(case / C.TRACK_PROPERTIES) in msg and "cannot parse" in msg
    assert "line" in msg


def test_missing_case(tmp_path):
    with pytest.raises(ConfigError, match="case directory not found"):
        load_config(tmp_path / "nope")


# --------------------------------------------------------------------------- fluid, gravity


@pytest.mark.parametrize("body, rho, nu", [
    ("nu [0 2 -1 0 0 0 0] 1e-06;", 1000.0, 1e-6),
    ("nu 1.5e-05;", 1000.0, 1.5e-5),
    ("nu nu [0 2 -1 0 0 0 0] 1e-06;", 1000.0, 1e-6),
    ("nu 1e-06;\nrho [1 -3 0 0 0 0 0] 998;", 998.0, 1e-6),
    ("rhoInf 1.2;\nnu 1.5e-05;", 1.2, 1.5e-5),
])
def test_read_transport(tmp_path, body, rho, nu):
    write(tmp_path, "constant/transportProperties", "transportModel Newtonian;\n" + body)
    r, mu, src = C.read_transport(tmp_path)
    assert r == rho and mu == pytest.approx(rho * nu)
    assert "transportProperties" in src
    if "rho" not in body:
        assert "assumed 1000" in src


def test_read_transport_physical_properties(tmp_path):
    write(tmp_path, "constant/physicalProperties", "viscosityModel constant;\nnu 2e-6;\n")
    assert C.read_transport(tmp_path)[:2] == (1000.0, pytest.approx(2e-3))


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
        C.read_transport(tmp_path)
    assert str(p) in str(e.value) and words in str(e.value)


def test_fluid_sources(tmp_path):
    case = tmp_path
    msg = error(case)  # no transportProperties, no fluid entries
    assert "transportProperties" in msg and "fluid { rho 1000; mu 1e-3; }" in msg
    cfg = load_config(case, {"fluid.mu": 2e-3})
    assert (cfg.fluid.rho, cfg.fluid.mu) == (1000.0, 2e-3) and "assumed" in cfg.fluid.source
    cfg = load_config(case, {"fluid.mu": 2e-3, "fluid.rho": 1.2})
    assert (cfg.fluid.rho, cfg.fluid.mu) == (1.2, 2e-3)
    write(case, "constant/transportProperties", "nu 1e-6;\nrho 900;\n")
    cfg = load_config(case, {"fluid.rho": 1100})  # nu from the case, rho from the user
    assert (cfg.fluid.rho, cfg.fluid.mu) == (1100.0, pytest.approx(1.1e-3))
    cfg = load_config(case, {"fluid.mu": 5e-3})
    assert (cfg.fluid.rho, cfg.fluid.mu) == (900.0, 5e-3)


def test_gravity_sources(case):
    assert load_config(case, {"gravity": "(1 2 3)"}).gravity == (1.0, 2.0, 3.0)
    (case / "constant" / "g").unlink()
    cfg = load_config(case)
    assert cfg.gravity == (0.0, 0.0, 0.0) and any("no constant/g" in n for n in cfg.notes)
    p = write(case, "constant/g", "value (0 -9.81);\n")
    msg = error(case)
    assert str(p) in msg and "entry 'value'" in msg


# --------------------------------------------------------------------------- patches


NAMES = ["inlet", "outlet", "wall", "sideA", "sideB", "sym"]
TYPES = ["patch", "patch", "wall", "wall", "wall", "symmetryPlane"]


def test_patch_interaction_defaults(case):
    kind, e_n, e_t = C.patch_interactions(load_config(case), NAMES, TYPES)
    assert kind.dtype == np.int8
    assert kind.tolist() == [C.ESCAPE, C.ESCAPE, C.DEPOSIT, C.DEPOSIT, C.DEPOSIT, C.REBOUND]
    assert e_n.tolist() == [1.0] * 6 and e_t.tolist() == [1.0] * 6


def test_patch_interaction_rules(case):
    track(case, """patches
{
    "side.*"  { type rebound; e 0.5; et 0.2; }
    sideB     { type escape; }                 // an exact name beats a regex
    "sideA|x" { type rebound; e 0.1; }         // a later regex beats an earlier one
    inlet     { type rebound; }
}
""")
    kind, e_n, e_t = C.patch_interactions(load_config(case), NAMES, TYPES)
    assert kind.tolist() == [C.REBOUND, C.ESCAPE, C.DEPOSIT, C.REBOUND, C.ESCAPE, C.REBOUND]
    assert e_n[3] == 0.1 and e_t[3] == 1.0


def test_patch_interaction_unknown_patch(case):
    track(case, "patches { walls { type rebound; } }\n")
    cfg = load_config(case)  # the mesh is not known yet: no error here
    with pytest.raises(ConfigError) as e:
        C.patch_interactions(cfg, NAMES, TYPES)
    msg = str(e.value)
    assert str(case / C.TRACK_PROPERTIES) in msg and "'patches.walls'" in msg
    assert "did you mean 'wall'" in msg and "inlet (patch)" in msg
    track(case, 'patches { "top.*" { type rebound; } }\n')
    with pytest.raises(ConfigError, match='patches."top.\\*"'):
        C.patch_interactions(load_config(case), NAMES, TYPES)


def test_check_injection_patch(case):
    cfg = load_config(case, {"injection.patch": "inlte"})
    C.check_injection_patch(load_config(case), NAMES)
    with pytest.raises(ConfigError) as e:
        C.check_injection_patch(cfg, NAMES)
    assert "'injection.patch'" in str(e.value) and "did you mean 'inlet'" in str(e.value)


# --------------------------------------------------------------------------- distributions

N = 200_000


def test_sample_fixed_and_number():
    rng = np.random.default_rng(0)
    assert np.all(C.sample_property(1e-6, 5, rng) == 1e-6)
    assert np.all(C.sample_property(Distribution("fixed", value=2.0), 3, rng) == 2.0)


def test_fixed_distribution_dict(case):
    cfg = load_config(case, {"particle.density": "{ distribution fixed; value 2500; }"})
    assert cfg.particle.density == Distribution("fixed", value=2500.0)


def test_sample_lognormal_moments():
    med, s = 1e-6, 0.3
    x = C.sample_property(Distribution("logNormal", median=med, sigma=s), N,
                          np.random.default_rng(1))
    # median of ln x: standard error sigma * sqrt(pi / 2N)
    se_med = s * math.sqrt(math.pi / (2 * N))
    assert abs(np.log(np.median(x)) - math.log(med)) < 5 * se_med
    # mean med * exp(s^2/2); standard error sd / sqrt(N), sd = mean sqrt(exp(s^2) - 1)
    mean = med * math.exp(s * s / 2)
    se_mean = mean * math.sqrt(math.exp(s * s) - 1) / math.sqrt(N)
    assert abs(x.mean() - mean) < 5 * se_mean
    # sigma of ln x: standard error s / sqrt(2N)
    assert abs(np.log(x).std() - s) < 5 * s / math.sqrt(2 * N)


def test_sample_uniform_moments():
    lo, hi = 1e-6, 3e-6
    x = C.sample_property(Distribution("uniform", min=lo, max=hi), N, np.random.default_rng(2))
    assert x.min() >= lo and x.max() <= hi
    assert abs(x.mean() - (lo + hi) / 2) < 5 * (hi - lo) / math.sqrt(12 * N)


def test_sample_normal_moments():
    mu, sd = 1000.0, 10.0
    x = C.sample_property(Distribution("normal", mean=mu, std=sd), N, np.random.default_rng(3))
    assert abs(x.mean() - mu) < 5 * sd / math.sqrt(N)
    assert abs(x.std() - sd) < 5 * sd / math.sqrt(2 * N)


def test_sample_truncated_normal_mean():
    mu, sd, lo, hi = 1e-6, 5e-7, 8e-7, 2e-6
    x = C.sample_property(Distribution("normal", mean=mu, std=sd, min=lo, max=hi), N,
                          np.random.default_rng(4))
    assert x.min() >= lo and x.max() <= hi
    a, b = (lo - mu) / sd, (hi - mu) / sd
    phi = lambda z: math.exp(-z * z / 2) / math.sqrt(2 * math.pi)  # noqa: E731
    mean = mu + sd * (phi(a) - phi(b)) / (ndtr(b) - ndtr(a))
    assert abs(x.mean() - mean) < 5 * sd / math.sqrt(N)  # truncated std < sd


def test_sample_truncated_lognormal_bounds_and_reproducible():
    d = Distribution("logNormal", median=1e-6, sigma=1.0, min=5e-7, max=2e-6)
    x = C.sample_property(d, 10_000, np.random.default_rng(5))
    assert x.min() >= 5e-7 and x.max() <= 2e-6
    # symmetric truncation in ln x keeps the median
    assert abs(np.log(np.median(x)) - math.log(1e-6)) < 5 * math.sqrt(math.pi / 2e4)
    y = C.sample_property(d, 10_000, np.random.default_rng(5))
    assert np.array_equal(x, y)


def test_sample_from_config(case):
    cfg = load_config(case, {"particle.diameter": "{ distribution uniform; min 1e-6; "
                                                  "max 2e-6; }"})
    d = C.sample_property(cfg.particle.diameter, 100, np.random.default_rng(0))
    assert d.shape == (100,) and np.all((d >= 1e-6) & (d <= 2e-6))


def test_main_prints(capsys):
    C.main([])
    assert "deltaT" in capsys.readouterr().out
    C.main(["--example"])
    assert capsys.readouterr().out == C.EXAMPLE_TRACK_PROPERTIES
