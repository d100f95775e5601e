"""Rigid aggregates of unequal spheres (definition, generators, rigid-body mobility from
the members' grand mobility, the overdamped / Brownian step, tracking in a case)."""
