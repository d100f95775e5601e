"""Mesh levels of a convergence study: each solved case's size and checkMesh quality.

A level is a solved copy of a bundled case (its Allrun run at one mesh size).  Its
``log.checkMesh`` (OpenFOAM's checkMesh, written by the Allrun) gives the quality figures
reported beside the efficiencies: the largest face non-orthogonality [deg] (and the mean),
the largest skewness and the largest cell aspect ratio; its ``log.summary`` (the Allrun's
own summary) gives the mesh-size setting (``h`` for the bend, ``hs`` for the collector).
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

_PATTERNS = {
    "cells": r"^\s*cells:\s+(\d+)",
    "points": r"^\s*points:\s+(\d+)",
    "max_non_orth_deg": r"Mesh non-orthogonality Max:\s*([0-9.eE+-]+)",
    "mean_non_orth_deg": r"Mesh non-orthogonality Max:\s*[0-9.eE+-]+\s+average:\s*([0-9.eE+-]+)",
    "max_skewness": r"Max skewness = ([0-9.eE+-]+)",
    "max_aspect_ratio": r"Max aspect ratio = ([0-9.eE+-]+)",
}


@dataclass(frozen=True)
class MeshQuality:
    """checkMesh figures of one mesh: cell and point counts, max and mean face
    non-orthogonality [deg], max skewness [-], max aspect ratio [-], and the number of
    faces checkMesh calls severely non-orthogonal (> 70 deg; 0 if it lists none)."""

    cells: int
    points: int
    max_non_orth_deg: float
    mean_non_orth_deg: float
    max_skewness: float
    max_aspect_ratio: float
    severe_non_orth_faces: int

    def as_dict(self) -> dict:
        """The fields as a plain dict (for JSON)."""
        return asdict(self)


def checkmesh_quality(case: Path) -> MeshQuality:
    """Parse ``<case>/log.checkMesh`` (OpenFOAM v1912 checkMesh output).

    Raises ValueError naming the file and the missing figure if the log is absent or
    incomplete (the case was not meshed by its Allrun).
    """
    path = Path(case) / "log.checkMesh"
    try:
        text = path.read_text()
    except OSError as exc:
        raise ValueError(f"{path}: cannot read checkMesh's log ({exc.strerror}); run "
                         f"{Path(case) / 'Allrun'} first (it runs checkMesh)") from None
    got: dict[str, float] = {}
    for key, pat in _PATTERNS.items():
        m = re.search(pat, text, re.MULTILINE)
        if m is None:
            raise ValueError(f"{path}: no '{pat}' line (figure {key}); expected the full "
                             "output of OpenFOAM's checkMesh: rerun the case's Allrun")
        got[key] = float(m.group(1))
    m = re.search(r"Number of severely non-orthogonal \(> [0-9.]+ degrees\) faces:\s*(\d+)",
                  text)
    return MeshQuality(int(got["cells"]), int(got["points"]), got["max_non_orth_deg"],
                       got["mean_non_orth_deg"], got["max_skewness"],
                       got["max_aspect_ratio"], int(m.group(1)) if m else 0)


def read_summary(case: Path) -> dict[str, str]:
    """``<case>/log.summary`` (key=value lines written by the Allrun) as a dict."""
    path = Path(case) / "log.summary"
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the Allrun's summary ({exc.strerror}); run "
                         f"{Path(case) / 'Allrun'} first (it writes log.summary)") from None
    return dict(line.split("=", 1) for line in lines if "=" in line)


def level_size(case: Path, key: str) -> float:
    """The mesh-size entry ``key`` [m] (``h`` or ``hs``) of the case's log.summary."""
    s = read_summary(case)
    try:
        return float(s[key])
    except (KeyError, ValueError):
        raise ValueError(f"{Path(case) / 'log.summary'}: no numeric entry '{key}' (the mesh "
                         f"size); entries: {sorted(s)}. Is this the right kind of case?"
                         ) from None


def merge_level_files(paths: Sequence[Path], same: Sequence[str], size_key: str) -> dict:
    """One convergence study from the JSON files of separate ``--levels`` runs.

    Each file is a dict with a "levels" list (each level a dict with the mesh size under
    ``size_key`` [m]) and the run's settings; the entries named in ``same`` (particles per
    point, time step, the list of Stk or sizes, ...) must agree between the files.  Returns
    the first file's dict with the levels of all files, coarse (largest size) first.
    Raises ValueError naming the file and the entry that does not fit.
    """
    metas = []
    for path in paths:
        try:
            m = json.loads(Path(path).read_text())
            if not isinstance(m, dict) or not isinstance(m.get("levels"), list):
                raise ValueError("no 'levels' list")
            metas.append(m)
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path}: not the JSON file of a --levels run ({exc})") from None
    for path, m in zip(paths, metas, strict=True):
        for key in same:
            if m.get(key) != metas[0].get(key):
                raise ValueError(f"{path}: '{key}' = {m.get(key)!r} differs from {paths[0]}'s "
                                 f"{metas[0].get(key)!r}: merge only runs made with the same "
                                 "settings")
    merged = dict(metas[0])
    merged["levels"] = sorted((lv for m in metas for lv in m["levels"]),
                              key=lambda lv: -float(lv[size_key]))
    return merged


def with_ext(stem: Path, ext: str) -> Path:
    """The output file ``stem`` + ``ext`` (``--out bend_0.1`` gives ``bend_0.1.csv``, not
    ``bend_0.csv``: the stem is never cut at a dot)."""
    return stem.with_name(stem.name + ext)
