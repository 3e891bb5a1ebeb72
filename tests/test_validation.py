"""Validation of the public API, table-driven: bad input to chainopt.simulate, optimize,
Rider(...)/Rider.with_, Excitation(...) and the Chainring constructors raises TypeError or
ValueError whose message names the argument, its value and the allowed range (or choices).

Each case is (kind, call, exception, fragments the message must contain).  Kinds: non-finite,
out of range, wrong type, bad choice, bad shape, unknown name.
"""

import collections
import math

import numpy as np
import pytest

import chainopt
from chainopt import Chainring, Excitation, Rider

RIDER = Rider.default()
RING = Chainring.circular()
EXC = Excitation.default()


def sim(**kw):
    return lambda: chainopt.simulate(RIDER, RING, EXC, **kw)


def opt(**kw):
    kw.setdefault("max_evals", 2)
    kw.setdefault("progress", False)
    return lambda: chainopt.optimize(RIDER, **kw)


def rider(**kw):
    return lambda: RIDER.with_(**kw)


def ring(**kw):
    base = dict(a=1.2, b=1.0, n1=1.0, n2=1.0, phi=0.0)
    base.update(kw)
    return lambda: Chainring(**base)


NONFINITE, RANGE, TYPE, CHOICE, SHAPE, NAME = ("non-finite", "out of range", "wrong type",
                                               "bad choice", "bad shape", "unknown name")
CASES = [
    # ---- chainopt.simulate
    (NONFINITE, sim(cadence_rpm=math.nan), ValueError, ["cadence_rpm", "finite", "nan"]),
    (NONFINITE, sim(cadence_rpm=math.inf), ValueError, ["cadence_rpm", "finite", "inf"]),
    (RANGE, sim(cadence_rpm=0.0), ValueError, ["cadence_rpm", "> 0", "0.0"]),
    (RANGE, sim(cadence_rpm=450.0), ValueError, ["cadence_rpm", "<= 400", "450.0"]),
    (TYPE, sim(cadence_rpm="90"), TypeError, ["cadence_rpm", "real number", "'90'"]),
    (TYPE, sim(cadence_rpm=True), TypeError, ["cadence_rpm", "real number", "True"]),
    (TYPE, sim(cadence_rpm=1j), TypeError, ["cadence_rpm", "real number", "1j"]),
    (RANGE, sim(cycles=0), ValueError, ["cycles", ">= 1", "0"]),
    (RANGE, sim(cycles=1001), ValueError, ["cycles", "<= 1000", "1001"]),
    (TYPE, sim(cycles=2.5), TypeError, ["cycles", "integer", "2.5"]),
    (RANGE, sim(rtol=0.0), ValueError, ["rtol", "> 0", "0.0"]),
    (RANGE, sim(rtol=0.5), ValueError, ["rtol", "<= 0.0001", "RTOL_MAX", "0.5"]),
    (RANGE, sim(atol=1e-2), ValueError, ["atol", "<= 0.0001", "ATOL_MAX", "0.01"]),
    (NONFINITE, sim(atol=math.inf), ValueError, ["atol", "finite", "inf"]),
    (RANGE, sim(samples_per_cycle=0), ValueError, ["samples_per_cycle", ">= 1", "0"]),
    (RANGE, sim(max_steps=5), ValueError, ["max_steps", ">= 10", "5"]),
    (RANGE, sim(nodes=15), ValueError, ["nodes", ">= 16", "15"]),
    (RANGE, sim(nodes=8193), ValueError, ["nodes", "<= 8192", "8193"]),
    (NONFINITE, sim(run_angle_deg=math.nan), ValueError, ["run_angle_deg", "finite", "nan"]),
    (CHOICE, sim(mode="polar"), ValueError, ["mode", "'chainline', 'paper'", "'polar'"]),
    (CHOICE, sim(mode=1), TypeError, ["mode", "'chainline', 'paper'", "1"]),
    (CHOICE, sim(linear_solver="lu"), ValueError, ["linear_solver", "'arrow', 'dense'", "'lu'"]),
    (TYPE, sim(record="yes"), TypeError, ["record", "True or False", "'yes'"]),
    (TYPE, lambda: chainopt.simulate("rider", RING), TypeError, ["rider", "chainopt.Rider", "str"]),
    (TYPE, lambda: chainopt.simulate(RIDER, RING.params), TypeError,
     ["ring", "chainopt.Chainring", "tuple"]),
    (TYPE, lambda: chainopt.simulate(RIDER, RING, EXC.vector), TypeError,
     ["excitation", "chainopt.Excitation", "ndarray"]),
    # ---- chainopt.optimize
    (NONFINITE, opt(cadence_rpm=math.nan), ValueError, ["cadence_rpm", "finite", "nan"]),
    (RANGE, opt(cadence_rpm=-60.0), ValueError, ["cadence_rpm", "> 0", "-60.0"]),
    (RANGE, opt(seed=-1), ValueError, ["seed", ">= 0", "-1"]),
    (TYPE, opt(seed=1.5), TypeError, ["seed", "integer", "1.5"]),
    (RANGE, opt(max_evals=0), ValueError, ["max_evals", ">= 1", "0"]),
    (TYPE, opt(max_evals=None), TypeError, ["max_evals", "integer", "None"]),
    (CHOICE, opt(ring="square"), ValueError, ["ring", "'free', 'ellipse', 'circular'", "'square'"]),
    (TYPE, opt(ring=3), TypeError, ["ring", "Chainring", "3"]),
    (CHOICE, opt(method="annealing"), ValueError, ["method", "'sa'", "'annealing'"]),
    (TYPE, opt(method=3), TypeError, ["method", "str", "3"]),
    (CHOICE, opt(method="pipeline:sa"), ValueError, ["method", "pipeline:GLOBAL+LOCAL",
                                                      "'pipeline:sa'"]),
    (CHOICE, opt(method="pipeline:XX+LN_BOBYQA"), ValueError,
     ["pipeline global method", "'GN_CRS2_LM'", "'XX'"]),
    (CHOICE, opt(method="pipeline:sa+XX"), ValueError,
     ["pipeline local method", "'LN_BOBYQA'", "'XX'"]),
    (CHOICE, opt(method="sa:fast"), ValueError, ["method", "no ':'", "'sa:fast'"]),
    (SHAPE, opt(x0=np.zeros(3)), ValueError, ["x0", "shape (45,)", "(3,)"]),
    (SHAPE, opt(x0=np.zeros((45, 1))), ValueError, ["x0", "shape (45,)", "(45, 1)"]),
    (SHAPE, opt(ring="circular", x0=np.zeros(45)), ValueError, ["x0", "shape (40,)", "(45,)"]),
    (NONFINITE, opt(x0=np.full(45, np.nan)), ValueError, ["x0", "finite", "nan"]),
    (RANGE, opt(x0=np.full(45, 5.0)), ValueError, ["x0[0]", "SAR.A", "5.0", "[0.0, 1.0]"]),
    (TYPE, opt(x0="x"), TypeError, ["x0", "real numbers", "<U1"]),
    (RANGE, opt(chains=0), ValueError, ["chains", ">= 1", "0"]),
    (RANGE, opt(threads=1000), ValueError, ["threads", "<= 256", "1000"]),
    (RANGE, opt(rtol=2.0), ValueError, ["rtol", "<= 0.0001", "2.0"]),
    (RANGE, opt(atol=0.0), ValueError, ["atol", "> 0", "0.0"]),
    (CHOICE, opt(mode="polar"), ValueError, ["mode", "'chainline', 'paper'", "'polar'"]),
    (RANGE, opt(cycles=0), ValueError, ["cycles", ">= 1", "0"]),
    (TYPE, opt(progress="yes"), TypeError, ["progress", "True or False", "'yes'"]),
    (TYPE, opt(sa_options="fast"), TypeError, ["sa_options", "dict", "'fast'"]),
    (NAME, opt(sa_options={"temperature": 3}), TypeError,
     ["sa_options", "'temperature'", "ns, nt, rt"]),
    (RANGE, opt(sa_options={"ns": 0}), ValueError, ["sa_options['ns']", ">= 1", "0"]),
    (RANGE, opt(sa_options={"rt": 1.5}), ValueError, ["sa_options['rt']", "< 1", "1.5"]),
    (TYPE, opt(sa_options={"nt": 1.5}), TypeError, ["sa_options['nt']", "integer", "1.5"]),
    (RANGE, opt(sa_options={"vm_fraction": 2.0}), ValueError,
     ["sa_options['vm_fraction']", "<= 1", "2.0"]),
    (SHAPE, opt(sa_options={"vm": np.ones(3)}), ValueError, ["sa_options['vm']", "(45,)", "(3,)"]),
    (RANGE, opt(checkpoint_every=-1.0), ValueError, ["checkpoint_every", ">= 0.0", "-1.0"]),
    (TYPE, opt(checkpoint=3), TypeError, ["checkpoint", "file path", "3"]),
    (TYPE, opt(resume="yes"), TypeError, ["resume", "True or False", "'yes'"]),
    (TYPE, lambda: chainopt.optimize("rider"), TypeError, ["rider", "chainopt.Rider", "str"]),
    # ---- Rider(...) / Rider.with_
    (NONFINITE, rider(hip_x=math.nan), ValueError, ["hip_x", "finite", "nan"]),
    (RANGE, rider(hip_y=5.0), ValueError, ["hip_y", "<= 2.0", "5.0"]),
    (RANGE, rider(pelvis_tilt_deg=-200.0), ValueError, ["pelvis_tilt_deg", ">= -180", "-200.0"]),
    (RANGE, rider(spindle_x=0.9), ValueError, ["spindle_x", "<= 0.5", "0.9"]),
    (RANGE, rider(pedal_angle0_deg=400.0), ValueError, ["pedal_angle0_deg", "<= 360", "400.0"]),
    (RANGE, rider(pedal_rate0=1e4), ValueError, ["pedal_rate0", "<= 1000", "10000.0"]),
    (RANGE, rider(crank_length=0.5), ValueError, ["crank_length", "<= 0.4", "0.5"]),
    (RANGE, rider(tau_act=0.0), ValueError, ["tau_act", "> 0", "0.0"]),
    (RANGE, rider(tau_deact=2.0), ValueError, ["tau_deact", "<= 1.0", "2.0"]),
    (RANGE, rider(tendon_strain=0.5), ValueError, ["tendon_strain", "<= 0.2", "0.5"]),
    (RANGE, rider(fiber_damping=0.0), ValueError, ["fiber_damping", "> 0", "0.0"]),
    (RANGE, rider(vmax=-1.0), ValueError, ["vmax", "> 0", "-1.0"]),
    (RANGE, rider(joint_damping=-0.1), ValueError, ["joint_damping", ">= 0.0", "-0.1"]),
    (RANGE, rider(conditional_blend_deg=30.0), ValueError,
     ["conditional_blend_deg", "<= 20.0", "30.0"]),
    (RANGE, rider(gravity=-9.8), ValueError, ["gravity", ">= 0.0", "-9.8"]),
    (TYPE, rider(tau_act="fast"), TypeError, ["tau_act", "real number", "'fast'"]),
    (TYPE, rider(hip_x=None), TypeError, ["hip_x", "real number", "None"]),
    (CHOICE, rider(passive="stiff"), ValueError, ["passive", "'anderson'", "'stiff'"]),
    (TYPE, rider(muscles_on="yes"), TypeError, ["muscles_on", "True or False", "'yes'"]),
    (TYPE, rider(passive_on=None), TypeError, ["passive_on", "True or False", "None"]),
    (TYPE, rider(name=3), TypeError, ["name", "str", "3"]),
    (TYPE, rider(wraps="none"), TypeError, ["wraps", "dict", "'none'"]),
    (TYPE, rider(model={}), TypeError, ["model", "dict", "read_osim"]),
    (NAME, rider(seat_height=0.7), TypeError, ["'seat_height'", "hip_x", "fields"]),
    # ---- Excitation(...)
    (SHAPE, lambda: Excitation(np.zeros((10, 3))), ValueError, ["params", "(10, 4)", "(10, 3)"]),
    (NONFINITE, lambda: Excitation(np.full((10, 4), np.nan)), ValueError,
     ["SAR A", "nan", "not finite"]),
    (RANGE, lambda: Excitation(np.r_[[[2.0, 0.1, 0.1, 2.0]], EXC.params[1:]]), ValueError,
     ["SAR A", "2.0", "outside [0"]),
    (RANGE, lambda: Excitation(np.r_[[[0.5, 0.1, 0.0, 2.0]], EXC.params[1:]]), ValueError,
     ["SAR sigma", "0.0", "[0.02, 0.5]"]),
    (TYPE, lambda: Excitation("pattern"), TypeError, ["params", "real numbers", "pattern"]),
    (TYPE, lambda: Excitation(np.full((10, 4), 1j)), TypeError, ["params", "real numbers",
                                                                 "complex"]),
    (SHAPE, lambda: Excitation.from_vector(np.zeros(39)), ValueError,
     ["excitation vector", "(40,)", "(39,)"]),
    (RANGE, lambda: EXC.with_group("VAS", A=1.5), ValueError, ["VAS A", "1.5", "outside [0"]),
    (NONFINITE, lambda: EXC.with_group("VAS", mu=math.inf), ValueError, ["VAS mu", "inf"]),
    (TYPE, lambda: EXC.with_group("VAS", n="x"), TypeError, ["n", "real number", "'x'"]),
    (NAME, lambda: EXC.with_group("VASTUS", A=0.5), ValueError, ["'VASTUS'", "VAS", "GMAX"]),
    (NAME, lambda: EXC.with_group("VAS", onset=0.5), TypeError, ["'onset'", "A"]),
    (NAME, lambda: Excitation.from_dict({"SAR": (0.5, 0.1, 0.1, 2.0)}), ValueError,
     ["missing muscle groups", "PSOAS"]),
    (RANGE, lambda: EXC(np.zeros(3), 0.0), ValueError, ["period", "> 0", "0.0"]),
    (CHOICE, lambda: EXC(np.zeros(3), 1.0, leg="middle"), ValueError,
     ["leg", "'right' or 'left'", "'middle'"]),
    # ---- Chainring constructors
    (RANGE, ring(a=0.0), ValueError, ["a", "> 0", "0.0"]),
    (RANGE, ring(b=-1.0), ValueError, ["b", "> 0", "-1.0"]),
    (NONFINITE, ring(b=math.inf), ValueError, ["b", "finite", "inf"]),
    (RANGE, ring(n1=2.5), ValueError, ["n1", "2.5", "> 2.0", "concave"]),
    (RANGE, ring(n2=1e-9), ValueError, ["n2", "1e-09", ">= 1e-06"]),
    (NONFINITE, ring(phi=math.nan), ValueError, ["phi", "finite", "nan"]),
    (RANGE, ring(a=1e300, b=1e-300), ValueError, ["a/b", "[0.01, 100]"]),
    (RANGE, ring(teeth=9), ValueError, ["teeth", ">= 10", "9"]),
    (TYPE, ring(teeth=42.5), TypeError, ["teeth", "integer", "42.5"]),
    (RANGE, ring(pitch=0.0), ValueError, ["pitch", "> 0", "0.0"]),
    (TYPE, ring(a="big"), TypeError, ["a", "real number", "'big'"]),
    (TYPE, ring(name=3), TypeError, ["name", "str", "3"]),
    (RANGE, lambda: Chainring.ellipse(0.9, 90), ValueError, ["ratio", ">= 1.0", "0.9"]),
    (RANGE, lambda: Chainring.ellipse(1e6, 90), ValueError, ["ratio", "<= 100", "1000000.0"]),
    (NONFINITE, lambda: Chainring.ellipse(1.2, math.inf), ValueError,
     ["orientation_deg", "finite", "inf"]),
    (TYPE, lambda: Chainring.ellipse(None, 90), TypeError, ["ratio", "real number", "None"]),
    (RANGE, lambda: Chainring.circular(teeth=5), ValueError, ["teeth", ">= 10", "5"]),
    (TYPE, lambda: Chainring.circular(teeth="42"), TypeError, ["teeth", "integer", "'42'"]),
    (RANGE, lambda: Chainring.circular(pitch=-0.01), ValueError, ["pitch", "> 0", "-0.01"]),
    (RANGE, lambda: Chainring.superellipse(1, 1, 2.01, 1, 0), ValueError, ["n1", "2.01", "2.0"]),
    (NONFINITE, lambda: Chainring.superellipse(1, 1, 1, 1, math.nan), ValueError,
     ["phi_deg", "finite", "nan"]),
    (RANGE, lambda: RING.with_(b=-1.0), ValueError, ["b", "> 0", "-1.0"]),
    (NAME, lambda: RING.with_(ratio=1.2), TypeError, ["'ratio'", "fields", "teeth"]),
    (CHOICE, lambda: chainopt.paper_optimum(75), ValueError, ["cadence_rpm", "60, 90, 120", "75"]),
]


@pytest.mark.parametrize("kind,call,exc,fragments", CASES,
                         ids=[f"{i:03d}-{c[0]}" for i, c in enumerate(CASES)])
def test_bad_input_is_rejected_with_a_clear_message(kind, call, exc, fragments):
    with pytest.raises(exc) as info:
        call()
    msg = str(info.value)
    missing = [f for f in fragments if f not in msg]
    assert not missing, f"message {msg!r} lacks {missing}"


def test_every_kind_is_covered(capsys):
    counts = collections.Counter(c[0] for c in CASES)
    with capsys.disabled():
        print("\nvalidation cases per kind: " + ", ".join(f"{k} {v}"
                                                          for k, v in sorted(counts.items())))
    assert set(counts) == {NONFINITE, RANGE, TYPE, CHOICE, SHAPE, NAME}
