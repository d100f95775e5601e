"""Hydrodynamic resistance: Stokes self terms now; Faxen terms live in the engine.

Many-body terms (RPY grand mobility, lubrication, near-wall corrections) go here.
"""

from .stokes import relaxation_time, rotational_drag, stokes_drag

__all__ = ["rotational_drag", "stokes_drag", "relaxation_time"]
