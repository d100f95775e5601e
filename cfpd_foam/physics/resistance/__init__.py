"""Hydrodynamic resistance of the particles: the Stokes self resistance and its
corrections (Cunningham slip, Schiller-Naumann finite Re; registered ``drag`` parts).

The wall-hindered and many-body (RPY, lubrication) resistances plug in here.
"""

from . import cunningham, schiller_naumann  # noqa: F401  (register the drag corrections)
from .stokes import relaxation_time, rotational_drag, self_resistance, stokes_drag

__all__ = ["relaxation_time", "rotational_drag", "self_resistance", "stokes_drag"]
