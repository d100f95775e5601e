"""Run folders: ``<case>/postProcessing/cfpd/<run>/``, one per run, never reused silently.

Runs without a name are numbered ``run_001``, ``run_002``, ... (one more than the highest
existing number, so the order of the folders is the order of the runs).  A named run
that exists already is refused unless ``overwrite=True``; then its folder is emptied,
but only if cfpd_foam made it (it holds the marker file ``.cfpd_run``).
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

from ..config import ConfigError

RUNS_DIR = Path("postProcessing") / "cfpd"
MARKER = ".cfpd_run"
_NUMBERED = re.compile(r"run_(\d+)")


def runs_root(case_dir: str | Path) -> Path:
    """``<case_dir>/postProcessing/cfpd`` (not created)."""
    return Path(case_dir) / RUNS_DIR


def next_run_name(case_dir: str | Path) -> str:
    """The next free numbered run name: ``run_NNN`` with NNN one above the highest used."""
    root = runs_root(case_dir)
    used = [int(m.group(1)) for p in (root.iterdir() if root.is_dir() else ())
            if (m := _NUMBERED.fullmatch(p.name))]
    return f"run_{max(used, default=0) + 1:03d}"


def _check_name(name: str) -> None:
    if (not name or name in (".", "..") or "/" in name or "\\" in name
            or name.strip() != name or name.startswith(".")):
        raise ConfigError(
            f"run name {name!r}: expected a plain folder name (no '/', not starting with '.', "
            "no surrounding spaces). Choose another name (entry 'name' or the command line)."
        )


def new_run_dir(case_dir: str | Path, name: str | None = None, overwrite: bool = False
                ) -> Path:
    """Create the output folder of a new run and return its path.

    Args:
        case_dir: the OpenFOAM case directory (must exist).
        name: run name; None gives the next free ``run_NNN``.
        overwrite: if the named run exists, empty and reuse its folder instead of refusing
            (only a folder made by cfpd_foam, i.e. holding ``.cfpd_run``, is emptied).
    Returns:
        ``<case_dir>/postProcessing/cfpd/<run>`` (created, with the marker file).
    Raises:
        ConfigError if the case does not exist, the name is not a plain folder name, or
        the run exists and ``overwrite`` is false.
    """
    case = Path(case_dir)
    if not case.is_dir():
        raise ConfigError(f"{case}: case directory not found; cannot create the run folder.")
    root = runs_root(case)
    root.mkdir(parents=True, exist_ok=True)
    if name is None:
        while True:  # another process may take the same number: retry
            run = root / next_run_name(case)
            try:
                run.mkdir()
                break
            except FileExistsError:
                continue
    else:
        _check_name(name)
        run = root / name
        if run.exists():
            if not overwrite:
                raise ConfigError(
                    f"{run}: run '{name}' exists already; it is not overwritten. Choose "
                    "another name (entry 'name' in constant/trackProperties, or the command "
                    "line), remove that folder yourself, or ask to overwrite it explicitly."
                )
            if not run.is_dir() or not (run / MARKER).is_file():
                raise ConfigError(
                    f"{run}: exists but was not made by cfpd_foam (no {MARKER} file inside); "
                    "it is left alone. Choose another run name."
                )
            shutil.rmtree(run)
        run.mkdir()
    (run / MARKER).write_text("cfpd_foam run folder\n")
    return run
