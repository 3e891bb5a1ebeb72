"""Budgets and Ctrl-C for every optimization method: ``nfev <= max_evals`` whatever the budget
(NLopt takes a maxeval of 0 or less as no limit; a pipeline's stages split the budget), and
Ctrl-C (SIGINT) returns the best point so far, for every method, in-process and through the
CLI."""

import math
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import chainopt
from chainopt.optimize import METHODS, NLOPT_GRADIENT, OptimizationError

DERIVATIVE_FREE = [m for m in METHODS if m not in NLOPT_GRADIENT + ("multistart", "converge")]
PIPELINES = ["pipeline:sa+LN_BOBYQA", "pipeline:GN_CRS2_LM+LN_SBPLX", "pipeline:sa+LD_SLSQP"]
GRADIENT = list(NLOPT_GRADIENT) + ["multistart", "converge"]


@pytest.fixture(scope="module")
def rider():
    return chainopt.Rider.default()


@pytest.mark.parametrize("method", DERIVATIVE_FREE + PIPELINES[:2])
@pytest.mark.parametrize("budget", [1, 2, 3, 4, 7])
def test_derivative_free_budgets_hold(rider, method, budget):
    t = time.perf_counter()
    try:
        r = chainopt.optimize(rider, 90, ring="circular", method=method, max_evals=budget,
                              progress=False, threads=1)
    except OptimizationError as exc:
        # DIRECT starts at the centre of the box, where the leg cannot reach the pedal
        assert method == "GN_DIRECT_L" and "failed" in str(exc)
        return
    assert 1 <= r.nfev <= budget, r.message
    assert math.isfinite(r.mean_crank_power)
    assert time.perf_counter() - t < 120  # a budget of 0 given to NLopt would never end


@pytest.mark.parametrize("method", GRADIENT + PIPELINES[2:])
@pytest.mark.parametrize("budget", [1, 3])
def test_gradient_budgets_hold(rider, method, budget):
    r = chainopt.optimize(rider, 90, ring="circular", method=method, max_evals=budget,
                          progress=False)
    assert 1 <= r.nfev <= budget, r.message
    assert "0 evaluations" not in r.message


def test_annealing_chains_never_exceed_the_budget(rider):
    r = chainopt.optimize(rider, 90, ring="circular", method="sa", chains=64, max_evals=50,
                          progress=False)
    assert r.nfev <= 50


def test_anneal_heat_up_fits_the_budget():
    from chainopt.anneal import anneal
    calls = []

    def f(X):
        calls.append(len(X))
        return -np.sum((X - 0.3) ** 2, axis=1)

    for budget in (1, 2, 5, 11, 40):
        calls.clear()
        res = anneal(f, np.zeros(3), -np.ones(3), np.ones(3), max_evals=budget, chains=4)
        assert sum(calls) == res.nfev <= budget


@pytest.fixture
def sigint_raises():
    """Python's own SIGINT handler for the test (a CI job may start with SIGINT ignored)."""
    prev = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, prev)


def _ctrl_c_after(seconds):
    t = threading.Timer(seconds, signal.raise_signal, (signal.SIGINT,))
    t.start()
    return t


@pytest.mark.parametrize("method", DERIVATIVE_FREE + GRADIENT + PIPELINES + ["pipeline"])
def test_ctrl_c_returns_the_best_point(rider, sigint_raises, method):
    """Ctrl-C while the method runs: no traceback, no exception, the best point so far
    (re-simulated), the message and ``interrupted`` say so; a pipeline skips its later stage."""
    # budgets that no method spends within the 1 s before Ctrl-C (60 gradient evaluations took
    # about 1 s on an unloaded machine)
    budget = 1000 if method in GRADIENT or method.endswith("LD_SLSQP") else 3000
    timer = _ctrl_c_after(1.0)
    try:
        r = chainopt.optimize(rider, 90, ring="circular", method=method, max_evals=budget,
                              progress=False, threads=1)
    except OptimizationError:
        # only DIRECT, whose first points all fail here, may end without a point
        assert method == "GN_DIRECT_L"
        return
    finally:
        timer.cancel()
    assert r.interrupted and "interrupted (Ctrl-C)" in r.message, r.message
    assert r.nfev < budget
    assert math.isfinite(r.mean_crank_power) and r.x is not None
    if method == "converge":
        # the best start's end, re-simulated at the verification tolerance; the history mixes
        # the annealing's values (rtol 1e-5) with the gradient stage's (1e-7): a value at 1e-5 is
        # within 1e-4 of a 1e-9 reference (bench/bench_tolerance.py), 10x that here
        assert r.objective_power == r.starts[0].mean_crank_power
        assert r.objective_power >= max(h for _, h in r.history) * (1 - 1e-3)
    else:
        assert r.objective_power >= max(h for _, h in r.history)  # the best evaluated point
    # Ctrl-C handling is undone: the next Ctrl-C raises as usual
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_ctrl_c_in_the_cli_prints_the_result_without_a_traceback(tmp_path):
    """``chainopt optimize --method pipeline`` (GN_CRS2_LM, whose Ctrl-C used to end in 2,400
    lines of traceback), SIGINT after a few seconds: exit 130 with one line, no traceback."""
    p = subprocess.Popen([sys.executable, "-m", "chainopt", "optimize", "--cadence", "90",
                          "--method", "pipeline", "--budget", "5000", "--out",
                          str(tmp_path / "out")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
                         env={**os.environ, "PYTHONUNBUFFERED": "1"})
    time.sleep(6.0)
    p.send_signal(signal.SIGINT)
    so, se = p.communicate(timeout=120)
    assert "Traceback" not in se and "Error" not in se, se[-3000:]
    assert p.returncode == 130 and "interrupted" in se, (p.returncode, se[-2000:])
