"""Output of a tracking run: run folders, the run recorder (H5MD frames, VTK frames and
checkpoints written as the run goes), VTK, H5MD and the fate summary.

The writers import pyvista/vtk and h5py only when first used.
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

from .rundir import new_run_dir, next_run_name
from .summary import format_summary, summarize, write_summary
from .trajectory import (
    Trajectory,
    mark_fates,
    new_trajectory,
    record,
    track_points,
    track_selection,
)

_LAZY = {
    "write_tracks": "vtk",
    "write_positions_series": "vtk",
    "write_positions_frame": "vtk",
    "write_pvd": "vtk",
    "H5MDWriter": "h5md",
    "read_state": "h5md",
    "read_trajectory": "h5md",
    "read_frames": "h5md",
}

__all__ = [
    "Trajectory", "format_summary", "mark_fates", "new_run_dir", "new_trajectory",
    "next_run_name", "record", "summarize", "track_points", "track_selection",
    "write_summary", *_LAZY,
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
