"""Tests of cfpd_foam.settings_types: the validators, what they say they expected, and
reading a dictionary file."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cfpd_foam.distributions import Distribution
from cfpd_foam.settings_types import (
    Bad,
    ConfigError,
    boolean,
    distribution,
    integer,
    number,
    optional_vector,
    read_dictionary,
    show,
    string,
    vector,
    word,
)


def expected(parse, value) -> Bad:
    with pytest.raises(Bad) as e:
        parse(value)
    return e.value


def test_number():
    assert number()(-3) == -3.0 and isinstance(number()(np.int64(2)), float)
    assert expected(number(0.0, unit="s"), 0).expected == "a positive number [s]"
    assert expected(number(0.0, strict=False), -1).expected == "a number >= 0"
    assert number(0.0, strict=False)(0) == 0.0
    assert expected(number(0.0, False, 1.0), 1.5).expected == "a number in [0, 1]"
    for bad in (True, "fast", math.inf, float("nan"), None):
        expected(number(), bad)
    assert "';' at the end" in expected(number(), (1e-3, "endTime", 1)).expected


def test_integer_word_boolean_string():
    assert integer(1)(4.0) == 4 and isinstance(integer(1)(4.0), int)
    assert expected(integer(1), 4.5).expected == "an integer >= 1"
    assert expected(integer(0), -1).expected == "an integer >= 0"
    assert word(("a", "b"))('"b"') == "b"
    assert expected(word(("a", "b")), "c").expected == "one of a | b"
    assert boolean(np.bool_(True)) is True and boolean(False) is False
    assert "true or false" in expected(boolean, 1).expected
    assert string('"my file.csv"') == "my file.csv" and string("word") == "word"
    for bad in ('""', 3, ""):
        expected(string, bad)


def test_vectors():
    assert vector()([1, 2, 3]) == (1.0, 2.0, 3.0)
    assert vector()(np.array([0, 0, -9.81])) == (0.0, 0.0, -9.81)
    assert expected(vector("m"), [1, 2]).expected == "a vector (x y z) [m]"
    expected(vector(), [1, 2, math.nan])
    expected(vector(), [1, 2, "x"])
    assert optional_vector("m")("none") is None
    assert optional_vector("m")([0, 0, 0]) == (0.0, 0.0, 0.0)


def test_distribution():
    parse = distribution("m")
    assert parse(1e-6) == Distribution("fixed", value=1e-6)
    d = parse({"distribution": "logNormal", "median": 1e-6, "sigma": 0.3, "max": 1e-5})
    assert d == Distribution("logNormal", median=1e-6, sigma=0.3, max=1e-5)
    b = expected(parse, {"distribution": "uniform", "min": 2.0, "max": 1.0})
    assert (b.sub, b.expected, b.got, b.has_got) == ("max", "0 < min < max", 1.0, True)
    b = expected(parse, {"median": 1.0})
    assert b.sub == "distribution" and not b.has_got
    b = expected(parse, {"distribution": "normal", "mean": 1.0, "std": 1.0, "sigma": 1})
    assert b.sub == "sigma" and "no entry 'sigma' in a normal distribution" in b.expected
    assert "sub-dictionary" in expected(parse, "small").expected


def test_show():
    assert show([0, 0, -9.81]) == "(0 0 -9.81)"
    assert show({"type": "box", "min": [0, 0, 0]}) == "{ type 'box'; min (0 0 0); }"
    assert show("x") == "'x'" and show(3) == "3"


def test_read_dictionary(tmp_path):
    p = tmp_path / "d"
    p.write_text("a 1;\nb { c (1 2 3); }\n")
    assert read_dictionary(p) == {"a": 1, "b": {"c": [1, 2, 3]}}
    with pytest.raises(ConfigError, match="file not found"):
        read_dictionary(tmp_path / "nope")
    p.write_text("a 1;\nb { c 2;\n")
    with pytest.raises(ConfigError, match="cannot parse"):
        read_dictionary(p)
