"""Many-body hydrodynamics of spheres in Stokes flow (chapter Eqs. 8-13, 25-27).

- ``rpy``: Rotne-Prager-Yamakawa grand mobility (FT level) of spheres of unequal radii,
  with the regularised overlapping forms, dense and matrix-free;
- ``wall``: wall-hindered self mobility of a sphere near a plane and its d/dh;
- ``brownian``: the Brownian factor B (B B^T = M): Cholesky or a Lanczos square root;
- ``options``: ``HydroOptions``, the switches of the hydrodynamics;
- ``step``: ``overdamped_step``, the Ermak-McCammon step the lockstep driver calls.
"""

from cfpd_foam.physics.hydro.options import HydroOptions
from cfpd_foam.physics.hydro.step import HydroStep, overdamped_step

__all__ = ["HydroOptions", "HydroStep", "overdamped_step"]
