"""cfpd_foam: finite-size particle dynamics (DHD) in frozen OpenFOAM flows."""

__version__ = "0.1.0"
