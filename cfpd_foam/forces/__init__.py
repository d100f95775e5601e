"""External force and torque terms Q^p (Eq. 8).

Each term is a pure function of the particle set (and, where needed, the flow) that
returns forces (N, 3) [N] and torques (N, 3) [N m]; ``total_external`` sums them.
Pairwise conservative terms (Lennard-Jones, DLVO, DPD conservative, ...) and
collisions plug in here as further terms.
"""

from .gravity import gravity_buoyancy

__all__ = ["gravity_buoyancy"]
