"""Fate summary of a run: how many particles deposited or escaped, where, and how fast.

``summarize`` counts fates (total and per patch) and transit times, and checks that every
injected particle is accounted for: injected = active + deposited + escaped + invalid (a
particle whose state became non-finite).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..particles import ACTIVE, DEPOSITED, ESCAPED, INVALID, ParticleSet

_COUNT_KEYS = ("injected", "active", "deposited", "escaped", "invalid", "transit_time",
               "deposition_time")


def _times(dt: np.ndarray) -> dict[str, float | int | None]:
    if dt.size == 0:
        return {"count": 0, "mean": None, "median": None, "min": None, "max": None}
    return {"count": int(dt.size), "mean": float(dt.mean()), "median": float(np.median(dt)),
            "min": float(dt.min()), "max": float(dt.max())}


def _per_patch(particles: ParticleSet, fate: int, names: Sequence[str]
               ) -> tuple[dict[str, int], dict[str, dict[str, Any]]]:
    sel = particles.fate == fate
    patch = particles.patch[sel]
    dt = (particles.t_fate - particles.t_inject)[sel]
    counts: dict[str, int] = {}
    times: dict[str, dict[str, Any]] = {}
    for i, name in enumerate(names):
        on = patch == i
        if on.any():
            counts[name] = int(on.sum())
            times[name] = _times(dt[on])
    return counts, times


def check_fates(particles: ParticleSet, n_patches: int) -> None:
    """Raise AssertionError (with a clear message) unless every particle has a valid fate:
    fate in {ACTIVE, DEPOSITED, ESCAPED, INVALID}, patch == -1 iff active or invalid,
    0 <= patch < n_patches otherwise, and a finite fate time for every particle with a
    fate."""
    n = particles.n
    fate, patch = particles.fate, particles.patch
    fates = (ACTIVE, DEPOSITED, ESCAPED, INVALID)
    n_act, n_dep, n_esc, n_inv = (int((fate == f).sum()) for f in fates)
    if n_act + n_dep + n_esc + n_inv != n:
        bad = np.unique(fate[~np.isin(fate, fates)])
        raise AssertionError(
            f"particle bookkeeping broken: injected {n} != active {n_act} + deposited {n_dep} "
            f"+ escaped {n_esc} + invalid {n_inv}; unknown fate values {bad.tolist()}. This "
            "is a bug in the engine, please report it."
        )
    done = fate != ACTIVE
    no_patch = (fate == ACTIVE) | (fate == INVALID)
    if np.any(patch[no_patch] != -1):
        raise AssertionError(f"{int(np.sum(patch[no_patch] != -1))} active or invalid "
                             "particles have a patch index (expected -1). This is a bug in "
                             "the engine.")
    bad = ~no_patch & ((patch < 0) | (patch >= n_patches))
    if bad.any():
        raise AssertionError(
            f"{int(bad.sum())} deposited/escaped particles have no valid patch index (in [0, "
            f"{n_patches})), e.g. id {int(particles.id[bad][0])} with patch "
            f"{int(patch[bad][0])}. This is a bug in the engine."
        )
    if np.any(~np.isfinite(particles.t_fate[done])):
        raise AssertionError("some deposited/escaped particles have no fate time. This is a "
                             "bug in the engine.")


def summarize(particles: ParticleSet, patch_names: Sequence[str],
              extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Fate counts and times of a run, as a JSON-able dict.

    Keys: ``injected``, ``active`` (counts); ``deposited`` and ``escaped`` as ``{"total",
    "fraction", "per_patch": {patch: count}}``; ``transit_time`` (escaped) and
    ``deposition_time`` (deposited): ``{patch: {"count", "mean", "median", "min", "max"}}``
    of t_fate - t_inject [s]; ``patch_names``; then the entries of ``extra`` (which may not
    reuse those keys).

    Raises AssertionError if injected != active + deposited + escaped (or the patch
    bookkeeping is inconsistent); that would be a bug, never a user mistake.
    """
    names = list(patch_names)
    check_fates(particles, len(names))
    n = particles.n
    dep_counts, dep_times = _per_patch(particles, DEPOSITED, names)
    esc_counts, esc_times = _per_patch(particles, ESCAPED, names)
    n_dep, n_esc = sum(dep_counts.values()), sum(esc_counts.values())
    n_act = int((particles.fate == ACTIVE).sum())
    n_inv = int((particles.fate == INVALID).sum())
    if n != n_act + n_dep + n_esc + n_inv:  # per-patch counts must add up as well
        raise AssertionError(f"injected {n} != active {n_act} + deposited {n_dep} + escaped "
                             f"{n_esc} + invalid {n_inv} (per-patch counts). This is a bug, "
                             "please report it.")

    def frac(c: int) -> float:
        return c / n if n else 0.0

    out: dict[str, Any] = {
        "injected": n,
        "active": n_act,
        "deposited": {"total": n_dep, "fraction": frac(n_dep), "per_patch": dep_counts},
        "escaped": {"total": n_esc, "fraction": frac(n_esc), "per_patch": esc_counts},
        # state became non-finite (NaN / inf) during the run: stopped there, counted apart
        "invalid": {"total": n_inv, "fraction": frac(n_inv)},
        "transit_time": esc_times,
        "deposition_time": dep_times,
        "patch_names": names,
    }
    for key, val in (extra or {}).items():
        if key in out:
            raise ValueError(f"extra key {key!r} would overwrite a summary entry")
        out[key] = val
    return out


def json_default(x: Any) -> Any:
    """``json.dumps`` fallback: numpy arrays and scalars to Python values, else str."""
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.integer, np.floating, np.bool_)):
        return x.item()
    return str(x)


def write_summary(path: str | Path, summary: Mapping[str, Any]) -> Path:
    """Write a summary dict as JSON (indent 2), atomically; numpy values are converted.
    Returns path."""
    from .atomic import write_text

    return write_text(path, json.dumps(summary, indent=2, default=json_default) + "\n")


def _fmt_t(x: float | None) -> str:
    return "-" if x is None else f"{x:.4g}"


def format_summary(summary: Mapping[str, Any]) -> str:
    """A readable table of a ``summarize`` result for the terminal."""
    n = summary["injected"]
    pct = (lambda c: f"{100.0 * c / n:6.2f} %") if n else (lambda c: "     - ")
    rows = [("active", "", summary["active"], None)]
    for fate, tkey in (("deposited", "deposition_time"), ("escaped", "transit_time")):
        for patch, c in summary[fate]["per_patch"].items():
            rows.append((fate, patch, c, summary[tkey].get(patch)))
        if not summary[fate]["per_patch"]:
            rows.append((fate, "", 0, None))
    wp = max([5] + [len(r[1]) for r in rows])
    head = (f"  {'fate':<10} {'patch':<{wp}} {'count':>9} {'share':>8}   "
            f"{'mean t [s]':>10} {'median t [s]':>12}")
    lines = [f"Particle fates ({n} injected; t = time from injection to fate)", head,
             "  " + "-" * (len(head) - 2)]
    for fate, patch, c, t in rows:
        mean = _fmt_t(t["mean"]) if t else "-"
        med = _fmt_t(t["median"]) if t else "-"
        lines.append(f"  {fate:<10} {patch:<{wp}} {c:>9d} {pct(c):>8}   {mean:>10} {med:>12}")
    a, d, e = summary["active"], summary["deposited"]["total"], summary["escaped"]["total"]
    inv = summary.get("invalid", {}).get("total", 0)
    if inv:
        lines.append(f"  {'invalid':<10} {'':<{wp}} {inv:>9d} {pct(inv):>8}   "
                     f"{'-':>10} {'-':>12}   (non-finite state)")
    lines.append("  " + "-" * (len(head) - 2))
    lines.append(f"  check: injected {n} = active {a} + deposited {d} + escaped {e}"
                 + (f" + invalid {inv}" if inv else "")
                 + ("  ok" if n == a + d + e + inv else "  MISMATCH"))
    extra = [(k, v) for k, v in summary.items() if k not in (*_COUNT_KEYS, "patch_names")]
    for k, v in extra:
        if isinstance(v, (str, int, float, bool)) or v is None:
            lines.append(f"  {k}: {v}")
    return "\n".join(lines)
