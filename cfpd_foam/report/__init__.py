"""The run report: fate table, capture efficiencies with Wilson intervals, residence times,
dimensionless numbers, deposition maps and pictures (``write_report``); the command
``python -m cfpd_foam report RUN_DIR`` (``cli.main``)."""

from .run_report import Report, fate_rows, write_report
from .stats import wilson_interval

__all__ = ["Report", "fate_rows", "wilson_interval", "write_report"]
