"""Hydrodynamic resistance of the particles: the Stokes self resistance now.

The wall-hindered and many-body (RPY, lubrication) resistances plug in here.
"""

from .stokes import relaxation_time, rotational_drag, self_resistance, stokes_drag

__all__ = ["relaxation_time", "rotational_drag", "self_resistance", "stokes_drag"]
