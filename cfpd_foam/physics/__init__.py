"""Physics parts of the DHD engine: force and torque terms, resistance, boundaries.

Each part is written once as a small numba function with a declaration
(``parts``); the stepping kernels of ``cfpd_foam.drivers`` are assembled from them.
"""
