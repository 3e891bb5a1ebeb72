"""The suite's reference numbers (tests/data/golden.json, written by tools/make_golden.py) and
the tolerances derived from them: ten times the error measured for the setting a test runs at,
the largest over the file's cases, so that a test holds on any machine whose integration error
is of the same size."""

import json
import os

with open(os.path.join(os.path.dirname(__file__), "data", "golden.json")) as _fh:
    GOLDEN = json.load(_fh)


def power(name: str) -> float:
    """Reference mean crank power [W] of a case (rtol = atol = 1e-10)."""
    return GOLDEN["power"][name]["watts"]


def power_rel_tol(rtol: float) -> float:
    """Relative tolerance of a mean crank power integrated at rtol = atol = ``rtol``: ten times
    the largest error measured at that setting over the file's cases."""
    key = f"{rtol:g}"
    return 10.0 * max(c["error"][key] for c in GOLDEN["power"].values())


def energy_residual_tol() -> float:
    """Bound on the relative energy residual at the default rtol 1e-5: ten times the largest
    measured."""
    return 10.0 * max(c["relative"] for c in GOLDEN["energy_residual"].values())
