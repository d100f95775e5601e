"""Run folders: ``<case>/postProcessing/cfpd/<run>/``, one per run, never reused silently.

Runs without a name are numbered ``run_001``, ``run_002``, ... (one more than the highest
existing number, so the order of the folders is the order of the runs).  A named run
that exists already is refused unless ``overwrite=True``; then the new run is written into
``.<name>.partial`` beside it and swapped in only when it has finished (``RunFolder.
commit``): a failed or interrupted run never destroys the earlier result.  Only a folder
cfpd_foam made (it holds the marker file ``.cfpd_run``) is ever replaced.

A run that has not finished holds the file ``UNFINISHED`` (why, and how to continue).
"""

from __future__ import annotations

import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

from ..config import ConfigError

RUNS_DIR = Path("postProcessing") / "cfpd"
MARKER = ".cfpd_run"
UNFINISHED = "UNFINISHED"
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


@dataclass
class RunFolder:
    """Where a run writes (``work``) and where its results end up (``final``): the same
    folder, or for ``--overwrite`` of an existing run the hidden ``.<name>.partial``."""

    work: Path
    final: Path

    @property
    def name(self) -> str:
        """The run name (the final folder's name)."""
        return self.final.name

    def mark_unfinished(self, text: str) -> None:
        """Write (replace) the UNFINISHED file with ``text``."""
        from .atomic import write_text

        write_text(self.work / UNFINISHED, text.rstrip() + "\n")

    def commit(self) -> Path:
        """The run finished: remove UNFINISHED and, when writing into a partial folder,
        swap it in for the earlier result (which is removed only then).  Returns the final
        folder."""
        (self.work / UNFINISHED).unlink(missing_ok=True)
        if self.work != self.final:
            old = self.final.with_name(f".{self.final.name}.old{os.getpid()}")
            if self.final.exists():
                os.replace(self.final, old)
            os.replace(self.work, self.final)
            if old.exists():
                shutil.rmtree(old)
            self.work = self.final
        return self.final


def partial_dir(case_dir: str | Path, name: str) -> Path:
    """The folder an ``--overwrite`` run of ``name`` writes into until it finishes."""
    return runs_root(case_dir) / f".{name}.partial"


def start_run(case_dir: str | Path, name: str | None = None, overwrite: bool = False
              ) -> RunFolder:
    """The run folder of a new run, marked unfinished (see ``new_run_dir``; with
    ``overwrite`` and an existing run, a fresh partial folder beside it)."""
    case = Path(case_dir)
    if name is not None and overwrite and (runs_root(case) / name).exists():
        final = runs_root(case) / name
        _check_name(name)
        if not final.is_dir() or not (final / MARKER).is_file():
            raise ConfigError(
                f"{final}: exists but was not made by cfpd_foam (no {MARKER} file inside); "
                "it is left alone. Choose another run name."
            )
        work = partial_dir(case, name)
        if work.exists():
            shutil.rmtree(work)
        work.mkdir()
        (work / MARKER).write_text("cfpd_foam run folder\n")
        folder = RunFolder(work, final)
    else:
        run = new_run_dir(case, name, overwrite=overwrite)
        folder = RunFolder(run, run)
    folder.mark_unfinished("this run has not finished (it is running, or it was stopped "
                           "before its first checkpoint)")
    return folder


def find_restart(case_dir: str | Path, name: str | None = None) -> RunFolder:
    """The unfinished run to continue: ``name``'s partial folder or folder, or, without a
    name, the most recently modified unfinished run folder of the case.

    Raises ConfigError (naming the folders looked at) if there is none, or if the named run
    finished or has no checkpoint.
    """
    from .checkpoint import CHECKPOINT

    case = Path(case_dir)
    root = runs_root(case)
    if name is not None:
        _check_name(name)
        for work in (partial_dir(case, name), root / name):
            if (work / UNFINISHED).is_file() and (work / CHECKPOINT).is_file():
                return RunFolder(work, root / name)
        if (root / name / MARKER).is_file() and not (root / name / UNFINISHED).exists():
            raise ConfigError(f"{root / name}: run '{name}' finished; there is nothing to "
                              "continue. Start a new run instead.")
        raise ConfigError(f"{root / name}: no unfinished run '{name}' with a checkpoint "
                          f"({CHECKPOINT}) here; it cannot be continued. Start a new run.")
    cands = [d for d in (root.iterdir() if root.is_dir() else ())
             if (d / UNFINISHED).is_file() and (d / CHECKPOINT).is_file()]
    if not cands:
        raise ConfigError(f"{root}: no unfinished run with a checkpoint to continue. Start "
                          "a new run (without --restart).")
    work = max(cands, key=lambda d: (d / CHECKPOINT).stat().st_mtime)
    final = work
    if work.name.startswith(".") and work.name.endswith(".partial"):
        final = root / work.name[1:-len(".partial")]
    return RunFolder(work, final)
