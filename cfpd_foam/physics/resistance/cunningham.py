"""Cunningham slip correction of the Stokes drag for particles in a gas.

When the particle is not large compared with the mean free path lambda of the gas, the
fluid slips at its surface and the drag is smaller than Stokes' by the factor Cc::

    beta = 6 pi mu a / Cc,     Cc = 1 + Kn (A1 + A2 exp(-A3 / Kn)),     Kn = 2 lambda / d

(Knudsen number on the particle radius; d = 2 a).  Default constants A1 = 1.257,
A2 = 0.400, A3 = 1.10 (Davies 1945), with the mean free path of air at 293.15 K and
101.325 kPa, lambda = 0.0665 um (Hinds 1999, Sec. 2.3).  Allen & Raabe (1985) give
A1 = 1.142, A2 = 0.558, A3 = 0.999 with lambda = 0.0673 um; set the parameters for those.
With the defaults Cc = 1.167 at d = 1 um, 2.905 at 0.1 um, 1.017 at 10 um.

Cc depends on the radius only: it is a constant factor of each particle's resistance, so
it enters the per-particle coefficient table of the exact update (``drivers.kernels.
step_coefficients``).  It corrects the translational drag (and with it tau_p and the
Brownian diffusivity kT Cc / (6 pi mu a)); the rotational resistance stays Kirchhoff's
8 pi mu a^3 (its slip correction has other constants).

References:
    C. N. Davies, Definitive equations for the fluid resistance of spheres, Proc. Phys.
        Soc. 57 (1945) 259-270.
    W. C. Hinds, Aerosol Technology, 2nd ed., Wiley (1999), Secs. 2.3 and 3.11.
    M. D. Allen, O. G. Raabe, Slip correction measurements of spherical solid aerosol
        particles in an improved Millikan apparatus, Aerosol Sci. Technol. 4 (1985) 269-286.
"""

from __future__ import annotations

import numpy as np

from ...settings_types import number
from ..parts import DragCorrection, Param, RunContext

MEAN_FREE_PATH_AIR = 0.0665e-6  # [m], air at 293.15 K, 101.325 kPa (Hinds 1999)
DAVIES = (1.257, 0.400, 1.10)


def cunningham_factor(d: np.ndarray, mean_free_path: float = MEAN_FREE_PATH_AIR,
                      A1: float = DAVIES[0], A2: float = DAVIES[1], A3: float = DAVIES[2]
                      ) -> np.ndarray:
    """Cc >= 1 of particles of diameter d (N,) [m] in a gas of mean free path [m]."""
    d = np.asarray(d, dtype=np.float64)
    kn = 2.0 * mean_free_path / d
    return 1.0 + kn * (A1 + A2 * np.exp(-A3 / kn))


class Cunningham(DragCorrection):
    name = "cunningham"
    help = ("Cunningham slip correction beta = 6 pi mu a / Cc, Cc = 1 + Kn (A1 + A2 "
            "exp(-A3/Kn)), Kn = 2 lambda / d (Davies 1945 constants; gas: air)")
    per_step = False
    params = (
        Param("meanFreePath", "6.65e-8", "m", "mean free path of the gas (air at 293 K, "
              "1 atm: 0.0665 um, Hinds 1999)", number(0.0, unit="m")),
        Param("A1", "1.257", "", "Cunningham constant A1 (Davies 1945)", number(0.0)),
        Param("A2", "0.4", "", "Cunningham constant A2", number(0.0)),
        Param("A3", "1.1", "", "Cunningham constant A3", number(0.0)),
    )

    @classmethod
    def factor(cls, values, ctx: RunContext, a: np.ndarray) -> np.ndarray:
        """(N,) 1 / Cc for radii a (N,) [m]."""
        cc = cunningham_factor(2.0 * np.asarray(a, dtype=np.float64),
                               float(values["meanFreePath"]), float(values["A1"]),
                               float(values["A2"]), float(values["A3"]))
        return 1.0 / cc
