"""Gravity on an aggregate: buoyant mass and its moment about the centre of mobility."""

from __future__ import annotations

import math

import numpy as np


def buoyant_loads(ptr: np.ndarray, offsets: np.ndarray, radii: np.ndarray,
                  rho_p: np.ndarray | float, rho_f: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Per aggregate the buoyant mass sum (rho_p,i - rho_f) 4/3 pi a_i^3 (A,) [kg] and its
    body-frame moment sum (rho_p,i - rho_f) 4/3 pi a_i^3 b_i (A, 3) [kg m]; ptr (A+1,),
    offsets b (M, 3) [m] from the centres, radii (M,) [m], rho_p (M,) or a number
    [kg/m^3], rho_f [kg/m^3]."""
    dm = (np.broadcast_to(np.asarray(rho_p, np.float64), radii.shape) - rho_f) \
        * (4.0 / 3.0) * math.pi * radii**3
    na = ptr.shape[0] - 1
    lab = np.repeat(np.arange(na), np.diff(ptr))
    weight = np.bincount(lab, weights=dm, minlength=na)
    moment = np.stack([np.bincount(lab, weights=dm * offsets[:, j], minlength=na)
                       for j in range(3)], axis=1)
    return weight, moment
