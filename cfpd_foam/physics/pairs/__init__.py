"""Interactions between particles: pair search, contacts during a step, pair forces.

``cells``: the O(N) hashed cell list (``candidate_pairs``); ``contact``: contacts found
during a step and resolved with the collision rule of ``cfpd_foam.collide``;
``base`` and ``forces``: the registered pair and wall force terms (Lennard-Jones, DPD,
DLVO); ``random``: the per-pair random number of the DPD noise.
"""
