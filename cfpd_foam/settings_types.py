"""Typed value checks shared by every reader of settings, and the error they lead to.

The schema (``config``), the case's own dictionaries (``foam.transport``) and the
parameters that physics parts declare (``physics.parts.Param``) all check the values that
foamlib returns with the validators below.  A validator takes the parsed dictionary value
and returns the Python value, or raises ``Bad`` saying what was expected; the caller, who
knows the file and the entry, turns that into a ``ConfigError`` naming file, entry, what
was expected and what to do.

Validators are either plain functions (``boolean``, ``string``) or factories returning one
(``number(lo, ...)``, ``integer(lo)``, ``word(choices)``, ``vector(unit)``,
``optional_vector(unit)``, ``distribution(unit)``).  This module imports nothing of the
package but ``distributions``, so that any module may use it without closing an import
circle through ``config``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .distributions import DISTRIBUTIONS, PARAMETERS, Distribution, truncated_mass

__all__ = [
    "ConfigError", "Bad", "Validator", "is_number", "real", "number", "integer", "word",
    "boolean", "string", "vector", "optional_vector", "distribution", "show", "rel",
    "read_dictionary", "stray_brace_line",
]

# a validator: parsed dictionary value -> Python value (raises Bad)
Validator = Callable[[Any], Any]


class ConfigError(Exception):
    """A mistake in the user's settings; the message says where, what, and what to do."""


class Bad(Exception):
    """A value does not fit: ``expected`` says what would (e.g. "a positive number [m]").

    Raised by the validators; the caller adds the file and entry and raises ConfigError.
    ``sub`` names a sub-entry that is wrong (e.g. ``sigma`` inside ``particle.diameter``),
    ``got`` its value when ``has_got`` (the message then shows it).
    """

    def __init__(self, expected: str, sub: str | None = None, got: Any = None,
                 has_got: bool = False):
        super().__init__(expected)
        self.expected = expected
        self.sub = sub
        self.got = got
        self.has_got = has_got


def is_number(x: Any) -> bool:
    """True for an int or float (numpy scalars included), False for bool and the rest."""
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)


def real(x: Any, what: str = "a number") -> float:
    """``x`` as a finite float, else ``Bad(what)`` (hinting at a missing ';' for a tuple,
    which is what foamlib makes of ``deltaT 1e-3`` followed by the next line)."""
    if not is_number(x) or not math.isfinite(float(x)):
        hint = ""
        if isinstance(x, tuple):
            hint = " (is the ';' at the end of this entry missing?)"
        raise Bad(what + hint)
    return float(x)


def number(lo: float | None = None, strict: bool = True, hi: float | None = None,
           unit: str = "") -> Validator:
    """A validator of a finite number in (lo, hi] (``strict``) or [lo, hi]; None: no bound.

    ``unit`` appears in the message, e.g. "a positive number [s]".
    """

    def describe() -> str:
        u = f" [{unit}]" if unit else ""
        if lo is None and hi is None:
            return f"a number{u}"
        if lo == 0 and strict and hi is None:
            return f"a positive number{u}"
        if lo is not None and hi is not None:
            return f"a number in [{lo:g}, {hi:g}]{u}"
        return f"a number {'>' if strict else '>='} {lo:g}{u}"

    def parse(x: Any) -> float:
        v = real(x, describe())
        if lo is not None and (v <= lo if strict else v < lo):
            raise Bad(describe())
        if hi is not None and v > hi:
            raise Bad(describe())
        return v

    return parse


def integer(lo: int, hi: int | None = None) -> Validator:
    """A validator of an integer >= lo (and <= hi if given; ``4`` and ``4.0`` pass, ``4.5``,
    nan and inf do not)."""

    def parse(x: Any) -> int:
        what = f"an integer >= {lo}" if hi is None else f"an integer in [{lo}, {hi}]"
        if (not is_number(x) or not math.isfinite(float(x)) or float(x) != int(x)
                or int(x) < lo or (hi is not None and int(x) > hi)):
            raise Bad(what)
        return int(x)

    return parse


def word(choices: Sequence[str]) -> Validator:
    """A validator of one of ``choices`` (quotes around the word are allowed)."""

    def parse(x: Any) -> str:
        if not isinstance(x, str) or x.strip('"') not in choices:
            raise Bad("one of " + " | ".join(choices))
        return x.strip('"')

    return parse


def boolean(x: Any) -> bool:
    """Validate a switch: true/false, on/off, yes/no (foamlib reads them as bool)."""
    if not isinstance(x, (bool, np.bool_)):
        raise Bad("true or false (also on/off, yes/no)")
    return bool(x)


def string(x: Any) -> str:
    """Validate a non-empty word or "quoted string"; returns it without the quotes."""
    if not isinstance(x, str) or not x.strip('"'):
        raise Bad('a word or a "quoted string"')
    return x[1:-1] if len(x) >= 2 and x[0] == x[-1] == '"' else x


def vector(unit: str = "") -> Validator:
    """A validator of a vector ``(x y z)`` of finite numbers; returns a 3-tuple of floats."""

    def parse(x: Any) -> tuple[float, float, float]:
        what = f"a vector (x y z){f' [{unit}]' if unit else ''}"
        if isinstance(x, np.ndarray):
            x = x.tolist()
        if not isinstance(x, (list, tuple)) or len(x) != 3 or not all(map(is_number, x)):
            raise Bad(what)
        v = tuple(float(c) for c in x)
        if not all(map(math.isfinite, v)):
            raise Bad(what)
        return v  # type: ignore[return-value]

    return parse


def optional_vector(unit: str = "") -> Validator:
    """As ``vector``, but the word ``none`` gives None."""
    vec = vector(unit)

    def parse(x: Any) -> tuple[float, float, float] | None:
        return None if x == "none" else vec(x)

    return parse


def distribution(unit: str) -> Validator:
    """A validator of a particle property: a positive number, or a sub-dictionary
    ``{ distribution logNormal|uniform|normal|fixed; ... }`` with the parameters that
    ``distributions.PARAMETERS`` lists for the kind; returns a ``Distribution``.

    Checks: no unknown or missing parameters, positive values (min/max >= 0), min < max,
    and for the truncated normal kinds that [min, max] holds a fair part of the
    distribution.  A wrong parameter raises ``Bad`` with ``sub`` naming it.
    """
    pos = number(0.0, True, unit=unit)
    nonneg = number(0.0, False, unit=unit)

    def parse(x: Any) -> Distribution:
        if is_number(x):
            return Distribution("fixed", value=pos(x))
        if not isinstance(x, Mapping):
            raise Bad(
                f"a positive number [{unit}] or a sub-dictionary "
                "{ distribution logNormal|uniform|normal; ... }"
            )
        kind = x.get("distribution")
        if kind is None:
            raise Bad("an entry 'distribution' (" + " | ".join(DISTRIBUTIONS) + ")",
                      sub="distribution", got=None, has_got=False)
        try:
            kind = word(DISTRIBUTIONS)(kind)
        except Bad as e:
            raise Bad(e.expected, sub="distribution", got=kind, has_got=True) from None
        required, optional = PARAMETERS[kind]
        allowed = required | optional | {"distribution"}
        for k in x:
            if k not in allowed:
                raise Bad(
                    f"no entry '{k}' in a {kind} distribution, which takes "
                    f"{', '.join(sorted(allowed))}; remove it", sub=k, got=x[k], has_got=True
                )
        for k in sorted(required):
            if k not in x:
                raise Bad(f"an entry '{k}' (required by distribution {kind})", sub=k)
        parsers = {"sigma": number(0.0, True), "std": pos, "min": nonneg, "max": nonneg}
        vals: dict[str, float] = {}
        for k in required | optional:
            if k in x:
                try:
                    vals[k] = parsers.get(k, pos)(x[k])
                except Bad as e:
                    raise Bad(e.expected, sub=k, got=x[k], has_got=True) from None
        d = Distribution(kind, **vals)
        lo = d.min if d.min is not None else 0.0
        hi = d.max if d.max is not None else math.inf
        if kind == "uniform" and not 0 < lo < hi:
            raise Bad("0 < min < max", sub="max", got=d.max, has_got=True)
        if not lo < hi:
            raise Bad(f"max > min = {lo:g}", sub="max", got=d.max, has_got=True)
        if kind in ("logNormal", "normal") and truncated_mass(d) < 1e-9:
            raise Bad(
                f"[min, max] = [{lo:g}, {hi:g}] to hold a fair part of the distribution "
                "(it holds almost none of it)", sub="min", got=d.min, has_got=True
            )
        return d

    return parse


# --------------------------------------------------------------------------------------
# Helpers of the messages, and reading a dictionary file
# --------------------------------------------------------------------------------------


def show(x: Any) -> str:
    """A parsed value as the user wrote it, for messages: lists as ``(a b c)``,
    sub-dictionaries as ``{ k v; }``, strings quoted by repr."""
    if isinstance(x, list):
        return "(" + " ".join(map(str, x)) + ")"
    if isinstance(x, tuple):
        return " ".join(map(str, x))
    if isinstance(x, dict):
        return "{ " + " ".join(f"{k} {show(v)};" for k, v in x.items()) + " }"
    return repr(x) if isinstance(x, str) else str(x)


def rel(path: Path, case: Path) -> str:
    """``path`` relative to the case directory when it is inside it, else as given."""
    try:
        return str(path.resolve().relative_to(case.resolve()))
    except ValueError:
        return str(path)


def read_dictionary(path: str | Path) -> dict[str, Any]:
    """Parse an OpenFOAM dictionary file with foamlib into nested Python dicts (no header).

    Raises ConfigError (naming the file) if it cannot be parsed.
    """
    from foamlib import FoamFile

    path = Path(path)
    try:
        data = path.read_bytes()
        if b"\x00" in data:
            raise ConfigError(f"{path}: is not a text file (it holds binary data). Expected "
                              "an OpenFOAM dictionary of 'keyword value;' entries.")
        text = data.decode("utf-8", errors="replace")
    except ConfigError:
        raise
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found.") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a folder, expected a dictionary file.") from None
    except OSError as e:
        raise ConfigError(f"{path}: cannot be read ({e.strerror or e}).") from None
    line = stray_brace_line(text)
    if line is not None:
        raise ConfigError(
            f"{path}, line {line}: a '}}' closes a block that was never opened; OpenFOAM "
            "would ignore everything after it. Remove it (or add the missing '{')."
        )
    try:
        d = FoamFile(path).as_dict()
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found.") from None
    except (ValueError, TypeError) as e:
        raise ConfigError(
            f"{path}: cannot parse this OpenFOAM dictionary:\n{e}\n"
            "Check the syntax near that place (every entry ends with ';', braces balance)."
        ) from None
    if None in d:
        raise ConfigError(f"{path}: expected a dictionary of 'keyword value;' entries.")
    return dict(d)


_TOKENS = re.compile(r'//[^\n]*|/\*.*?\*/|"(?:\\.|[^"\\])*"|[{}]', re.S)


def stray_brace_line(text: str) -> int | None:
    """The 1-based line of the first ``}`` that closes no open ``{`` in an OpenFOAM
    dictionary text (comments and quoted strings skipped), else None.

    foamlib, like OpenFOAM's ``dictionary::read``, stops reading at such a brace and
    silently drops everything after it.
    """
    depth = 0
    for m in _TOKENS.finditer(text):
        tok = m.group()
        if tok == "{":
            depth += 1
        elif tok == "}":
            depth -= 1
            if depth < 0:
                return text.count("\n", 0, m.start()) + 1
    return None
