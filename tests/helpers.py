"""Shared test helpers: the one list of damping laws every engine test runs over."""

import mckibben as mk

FRICTIONS = ("none", "viscous", "textile", "coulomb")


def section22(friction="viscous", **kw):
    """The Section 2.2 plant with one damping law."""
    return mk.MusclePlant.from_ratios(friction=friction, **kw)
