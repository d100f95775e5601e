"""Force and torque terms Q^p (Eq. 8), one module each; importing registers them.

A new term is one module here (a ``parts.ForceTerm`` subclass with its kernel and
parameters) plus its import below.
"""

from . import gravity, lift  # noqa: F401
