"""The hip wraps fitted to Rajagopal 2016's moment arms (python/chainopt/data/
pedaling_wraps_rajagopal.json, tools/design_hip_wraps.py --fit rajagopal; the model study's
``wraps-rajagopal``): the file's columns are what tests/pathref.py computes and what the
package's paths give, the gluteal cylinders are the default file's, and the fit is as close to
Rajagopal's hip flexion moment arms over 20-120 deg as its rationale says, closer than the
default wraps."""

import json
import math

import numpy as np
import pytest

import chainopt
from chainopt import model_study as M
from chainopt.rider import RAJAGOPAL_WRAP_FILE

from test_wraps_ref import CM, KNEE, doc, length, model, r_hip  # noqa: F401 (fixtures)

FIT = ("iliacus_r", "psoas_r")


@pytest.fixture(scope="module")
def fit():
    with open(RAJAGOPAL_WRAP_FILE, encoding="utf-8") as f:
        return json.load(f)


def test_gluteal_cylinders_are_the_defaults(fit, doc):
    assert fit["format"] == "chainopt-wraps/1" and sorted(fit["wraps"]) == sorted(doc["wraps"])
    for m, w in fit["wraps"].items():
        if m not in FIT:
            assert w == doc["wraps"][m], m
        else:
            assert w["removed_points"] == doc["wraps"][m]["removed_points"]
            assert w["side"] == -1 and w["radius"] >= 0.03 and w["rationale"]


@pytest.mark.parametrize("muscle", FIT)
def test_columns_match_pathref(model, fit, muscle):
    tab = fit["target_moment_arms_cm"][muscle]
    for deg, wrapped, dl in zip(tab["hip_flexion_deg"], tab["chainopt_wrapped"],
                                tab["length_change_mm"]):
        assert r_hip(model, muscle, deg, fit) / CM == pytest.approx(wrapped, abs=2e-4)
        change = length(model, muscle, math.radians(deg), fit) - \
            length(model, muscle, math.radians(deg))
        assert change * 1000.0 == pytest.approx(dl, abs=2e-3)


@pytest.mark.parametrize("muscle", FIT)
def test_the_package_paths_give_the_files_arms(fit, muscle):
    """The file's columns are rounded to 1e-4 cm; the package's path and pathref agree to
    3.5e-9 cm (measured)."""
    rider = chainopt.Rider.default(wraps=fit["wraps"], conditional_blend_deg=0.0)
    idx = rider.path_index()[muscle]
    tab = fit["target_moment_arms_cm"][muscle]
    for deg, wrapped in zip(tab["hip_flexion_deg"], tab["chainopt_wrapped"]):
        _, arm = rider.core.path_length(idx, np.array([math.radians(deg), KNEE, 0.0]))
        assert arm[0] / CM == pytest.approx(wrapped, abs=1e-4), deg


@pytest.mark.parametrize("muscle, rms_cm", [("iliacus_r", 0.82), ("psoas_r", 1.21)])
def test_fit_is_closer_to_rajagopal_than_the_default_wraps(fit, doc, muscle, rms_cm):
    """RMS of (arm - Rajagopal 2016) over hip flexion 20-120 deg: 0.82 and 1.21 cm for the fit
    (the design's numbers, in its rationale), 1.63 and 1.63 cm for the default wraps."""
    tab = fit["target_moment_arms_cm"][muscle]
    deg = np.asarray(tab["hip_flexion_deg"])
    sel = (deg >= 20.0) & (deg <= 120.0)
    raj = np.asarray(tab["rajagopal2016"])[sel]
    rms = lambda col: float(np.sqrt(np.mean((np.asarray(col)[sel] - raj) ** 2)))  # noqa: E731
    assert rms(tab["chainopt_wrapped"]) == pytest.approx(rms_cm, abs=0.006)
    assert rms(tab["chainopt_wrapped"]) < rms(
        doc["target_moment_arms_cm"][muscle]["chainopt_wrapped"]) - 0.4


def test_the_study_alternative_uses_the_fit_with_scaled_slack(fit):
    r = M.alternative_rider("wraps-rajagopal", chainopt.Rider.default())
    assert r.wraps == fit["wraps"] and r.wrap_slack == "scaled"
    assert M.ALTERNATIVES["wraps-rajagopal"].versus == "wrap-slack"
