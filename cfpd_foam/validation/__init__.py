"""Validation studies on the bundled cases: the runs and the published results they are
compared with (used by the scripts in ``scripts/`` and by the end-to-end tests)."""
