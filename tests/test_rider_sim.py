"""The rider model and the forward-dynamic simulation: physical facts and cross-checks."""

import json
import math
import os

import numpy as np
import pytest

import chainopt
from chainopt import Chainring, Excitation, Rider, paper_optimum, simulate
from chainopt.rider import ACTUATORS

import golden

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
SHARED = os.path.join(REPO, "..", "shared", "reference", "opensim-models")


@pytest.fixture(scope="module")
def rider():
    return Rider.default()


@pytest.fixture(scope="module")
def exact_rider():
    """File semantics: exact conditional-point switches, no wrap surfaces."""
    return Rider.default(conditional_blend_deg=0.0, wraps={})


@pytest.fixture(scope="module")
def sim90(rider):
    return simulate(rider, Chainring.circular(), Excitation.default(), cadence_rpm=90)


# ------------------------------------------------------------------------ model data
def test_actuators_and_groups_are_the_papers():
    assert len(ACTUATORS) == 15
    groups = [a[1] for a in ACTUATORS]
    assert sorted(set(groups)) == sorted(chainopt.GROUPS)
    counts = {g: groups.count(g) for g in chainopt.GROUPS}
    assert counts == {"SAR": 1, "PSOAS": 2, "RF": 1, "VAS": 3, "TA": 1, "SOL": 1, "GAS": 1,
                      "BFsh": 1, "HAMS": 2, "GMAX": 2}


def test_lumping_rule(rider):
    mus = rider.model["muscles"]
    acts = {a["name"]: a for a in rider.actuator_parameters()}
    g = acts["GAS"]
    f = np.array([mus["med_gas_r"]["max_isometric_force"], mus["lat_gas_r"]["max_isometric_force"]])
    assert g["f0"] == pytest.approx(1558 + 683)
    w = f / f.sum()
    assert g["lopt"] == pytest.approx(w @ [0.06, 0.064])
    assert g["lts"] == pytest.approx(w @ [0.39, 0.38])
    # the lumped length is the weighted mean of the member lengths
    q = np.radians([60.0, -70.0, 5.0])
    idx = rider.path_index()
    Lm = [rider.core.path_length(idx[n], q)[0] for n in ("med_gas_r", "lat_gas_r")]
    k = rider.actuator_names.index("GAS")
    assert rider.core.actuator_length(k, q)[0] == pytest.approx(w @ Lm, rel=1e-14)


def test_data_file_reproduces_the_osim():
    # the verbatim model file shipped with the package (sha256 in python/chainopt/data/README.md)
    from chainopt import osim
    from chainopt.rider import GAIT2392_OSIM as path


    fresh = osim.read_osim(path)
    with open(os.path.join(REPO, "python", "chainopt", "data", "gait2392_rider.json")) as fh:
        shipped = json.load(fh)
    assert fresh == shipped
    assert "CC BY 3.0" in shipped["source"]["license"] or "3.0" in shipped["source"]["license"]
    # from_osim builds the same C model as the default
    a = Rider.from_osim(path).spec()
    b = Rider.default().spec()
    assert json.dumps(a, default=lambda x: np.asarray(x).tolist(), sort_keys=True) == \
        json.dumps(b, default=lambda x: np.asarray(x).tolist(), sort_keys=True)


# -------------------------------------------------------------- path geometry vs OpenSim
def _reference(name):
    with open(os.path.join(HERE, "data", name)) as fh:
        return json.load(fh)


def test_path_lengths_match_opensim_gait2392(exact_rider):
    """OpenSim 4.6 lengths of the gait2392 muscles (tests/data, tools/opensim_reference_
    lengths.py).  The project's ankle axis is sagittal, so muscles crossing the ankle are compared
    where the ankle angle is 0 (the oblique axis then does not matter); hip and knee muscles on
    the whole grid.  With the file's exact semantics the agreement is rounding."""
    ref = _reference("opensim_gait2392_lengths.json")
    idx = exact_rider.path_index()
    ankle_muscles = {"med_gas_r", "lat_gas_r", "soleus_r", "tib_ant_r"}
    worst = 0.0
    for mus, arr in ref["lengths"].items():
        arr = np.asarray(arr)
        for i, h in enumerate(ref["hip_deg"]):
            for j, k in enumerate(ref["knee_deg"]):
                for l, a in enumerate(ref["ankle_deg"]):
                    if mus in ankle_muscles and a != 0:
                        continue
                    L, _ = exact_rider.core.path_length(idx[mus], np.radians([h, k, a]))
                    worst = max(worst, abs(L - arr[i, j, l]))
    assert worst < 1e-9


def test_ankle_muscle_lengths_match_opensim_with_a_sagittal_ankle(exact_rider):
    """gait10dof18musc has gait2392's paths with a pin ankle about tibia z: the project's ankle."""
    ref = _reference("opensim_gait10dof18musc_lengths.json")
    idx = exact_rider.path_index()
    same = {"soleus_r": "soleus_r", "tib_ant_r": "tib_ant_r", "gastroc_r": "med_gas_r",
            "rect_fem_r": "rect_fem_r", "bifemsh_r": "bifemsh_r", "vasti_r": "vas_int_r",
            "hamstrings_r": "bifemlh_r"}
    worst = 0.0
    for m10, m2392 in same.items():
        arr = np.asarray(ref["lengths"][m10])
        for i, h in enumerate(ref["hip_deg"]):
            for j, k in enumerate(ref["knee_deg"]):
                for l, a in enumerate(ref["ankle_deg"]):
                    L, _ = exact_rider.core.path_length(idx[m2392], np.radians([h, k, a]))
                    worst = max(worst, abs(L - arr[i, j, l]))
    assert worst < 1e-9


def test_smoothed_switches_stay_within_a_millimetre_of_opensim(rider):
    ref = _reference("opensim_gait2392_lengths.json")
    idx = rider.path_index()
    wrapped = set(rider.wraps)
    worst = 0.0
    for mus, arr in ref["lengths"].items():
        if mus in wrapped or mus in {"med_gas_r", "lat_gas_r", "soleus_r", "tib_ant_r"}:
            continue
        arr = np.asarray(arr)
        for i, h in enumerate(ref["hip_deg"]):
            for j, k in enumerate(ref["knee_deg"]):
                L, _ = rider.core.path_length(idx[mus], np.radians([h, k, 0.0]))
                worst = max(worst, abs(L - arr[i, j, 2]))
    assert worst < 1e-3


def test_moment_arms_equal_minus_dlength_dangle(rider):
    """Analytic -dL/dq of every actuator against central differences of the C lengths
    (h = 1e-6 rad: truncation ~h^2 L''' ~ 1e-13 m, rounding ~1e-16 / h ~ 1e-10 m)."""
    rng = np.random.default_rng(3)
    for _ in range(40):
        q = np.radians([rng.uniform(30, 115), -rng.uniform(30, 118), rng.uniform(-30, 30)])
        for k in range(rider.core.nact):
            _, arm = rider.core.actuator_length(k, q)
            for j in range(3):
                dq = np.zeros(3)
                dq[j] = 1e-6
                lp = rider.core.actuator_length(k, q + dq)[0]
                lm = rider.core.actuator_length(k, q - dq)[0]
                assert arm[j] == pytest.approx(-(lp - lm) / 2e-6, abs=2e-8)


def test_moment_arms_match_opensim(exact_rider):
    """OpenSim's computeMomentArm: hip and knee arms of the gait2392 muscles (ankle at 0), ankle
    arms from gait10dof18musc (the sagittal ankle axis the project uses).  Knee -120 deg is
    excluded: OpenSim clamps the moving points there but not its moment-arm derivative."""
    idx = exact_rider.path_index()
    worst = 0.0
    ref = _reference("opensim_gait2392_lengths.json")
    for mus, d in ref["moment_arms"].items():
        for cname, j in (("hip_flexion_r", 0), ("knee_angle_r", 1)):
            if cname not in d:
                continue
            arr = np.asarray(d[cname])
            for i, h in enumerate(ref["hip_deg"]):
                for jj, k in enumerate(ref["knee_deg"]):
                    if k <= -119.9:
                        continue
                    _, arm = exact_rider.core.path_length(idx[mus], np.radians([h, k, 0.0]))
                    worst = max(worst, abs(arm[j] - arr[i, jj, 2]))
    ref = _reference("opensim_gait10dof18musc_lengths.json")
    for m10, m2392 in (("soleus_r", "soleus_r"), ("tib_ant_r", "tib_ant_r"),
                       ("gastroc_r", "med_gas_r")):
        arr = np.asarray(ref["moment_arms"][m10]["ankle_angle_r"])
        for i, h in enumerate(ref["hip_deg"]):
            for jj, k in enumerate(ref["knee_deg"]):
                for l, a in enumerate(ref["ankle_deg"]):
                    _, arm = exact_rider.core.path_length(idx[m2392], np.radians([h, k, a]))
                    worst = max(worst, abs(arm[2] - arr[i, jj, l]))
    assert worst < 1e-8


# ----------------------------------------------------------------------- muscle model
def test_static_tendon_force_is_f0_cos_alpha0(rider):
    """At optimal fiber length, full activation and zero velocity: F_T = F0 cos(alpha0)."""
    kt = math.log(6.0) / rider.tendon_strain
    for k, a in enumerate(rider.actuator_parameters()):
        c0 = math.cos(a["alpha0"])
        strain = math.log(1.0 + c0 / 0.2) / kt  # f_T(strain) = cos(alpha0)
        lmt = a["lopt"] * c0 + a["lts"] * (1.0 + strain)
        ft, v = rider.core.muscle_force(k, 1.0, 1.0, lmt)
        assert ft == pytest.approx(a["f0"] * c0, rel=1e-12)
        assert v == pytest.approx(0.0, abs=1e-10)
        assert rider.core.equilibrium(k, 1.0, lmt) == pytest.approx(1.0, abs=1e-10)


def test_muscle_curves():
    f, _ = chainopt._core.curve("fl_active", np.array([1.0]))
    assert f[0] == pytest.approx(1.0, abs=1e-12)
    f, _ = chainopt._core.curve("fv", np.array([-1.0, 0.0, 1.0]))
    assert f == pytest.approx([0.0, 1.0, 1.794], abs=2e-3)
    f, df = chainopt._core.curve("fl_passive", np.array([0.9, 1.0, 1.6]))
    assert f == pytest.approx([0.0, 0.0, 1.0], abs=1e-14) and df[1] == 0.0
    f, _ = chainopt._core.curve("tendon", np.array([0.99, 1.0, 1.033]), 0.033)
    # slack below the smoothed toe (|strain| < 0.2 * 3.3 %), F0 at 3.3 % strain
    assert f[0] == 0.0 and f[2] == pytest.approx(1.0, abs=1e-12)
    assert 0.0 < f[1] < 0.2 * (np.exp(np.log(6.0) * 0.2) - 1.0)
    v = np.linspace(-0.9, 0.9, 7)
    fv, _ = chainopt._core.curve("fv", v)
    back, _ = chainopt._core.curve("fv_inverse", fv)
    assert back == pytest.approx(v, abs=1e-12)


# ------------------------------------------------------------------------ dynamics
@pytest.mark.parametrize("rpm", [60, 120])
@pytest.mark.parametrize("ring", [Chainring.circular(), paper_optimum(60)], ids=["circle", "oval"])
def test_energy_balance(rider, ring, rpm):
    """crank work = musculotendon work + passive joint work - change of leg mechanical energy,
    over the analysed cycle, within 0.5 % of the crank work (the model's requirement), and the
    relative residual (integration error) within ten times the largest measured at this
    tolerance (tests/data/golden.json: 1.2e-5 to 7.3e-5 on these four cases; another CPU's libm
    paths gave 1.27e-4 for oval-120) and below the warning threshold."""
    res = simulate(rider, ring, Excitation.default(), cadence_rpm=rpm, record=False)
    e = res.energy
    assert abs(e.residual.sum()) < 5e-3 * abs(e.crank_work.sum())
    assert e.relative_residual < golden.energy_residual_tol()
    assert res.energy_residual == e.relative_residual and res.accurate
    assert golden.energy_residual_tol() <= chainopt.ENERGY_RESIDUAL_MAX


def test_power_balance_without_muscles_and_passive_moments(rider):
    """A passive linkage driven by the crank: dE/dt = -crank power at every state.  dE/dt by
    central differences along the flow (the state advanced by +-h ydot, the crank by +-h);
    error O(h^2).  (Without muscles the foot falls freely and the leg soon reaches its singular
    straight pose, so the check is instantaneous, over many states of a muscle-driven cycle.)"""
    r = rider.with_(muscles_on=False, passive_on=False)
    m = r.core
    res = simulate(rider, Chainring.ellipse(1.3, 80), cadence_rpm=90, cycles=1,
                   samples_per_cycle=24)
    exc = Excitation.default().vector
    ring = res.ring
    na = m.nact
    h = 1e-6
    for k in range(0, 24):
        t = res.time[k]
        y = np.zeros(m.ny)
        y[0] = res.pedal_angle[k, 0] - math.radians(r.pelvis_tilt_deg)
        y[1] = res.joint_velocities[k, 0].sum()
        y[2 + na:2 + 2 * na] = 1.0

        def at(tt, yy):
            th, w, al = ring.crank_motion(np.array([tt]), 90.0)
            return m.leg_eval(th[0], w[0], al[0], tt / res.period, exc, yy)

        f, out = at(t, y)
        ep = at(t + h, y + h * f)[1]["energy"]
        em = at(t - h, y - h * f)[1]["energy"]
        dE = (ep - em) / (2 * h)
        assert out["crank_power"] == pytest.approx(-dE, abs=1e-5 * (1 + abs(dE)))


def test_energy_balance_with_muscles_off_over_a_short_interval(rider):
    """Integrated form over the part of a cycle the passive leg survives (the crank moves the leg
    and gravity; no muscles, no passive moments): crank work = -(E_end - E_start)."""
    r = rider.with_(muscles_on=False, passive_on=False)
    try:
        res = simulate(r, Chainring.circular(), cadence_rpm=120, cycles=1,
                       samples_per_cycle=400)
    except chainopt.IntegrationError as exc:
        pytest.skip(f"the passive leg reached its singular pose: {exc}")
    e = res.energy
    assert np.abs(e.residual).max() < 5e-3 * np.abs(e.crank_work).max() + 1e-6


def test_left_and_right_legs_are_half_a_cycle_apart(sim90):
    res = sim90
    spc = res.samples_per_cycle
    c = res.cycle()
    right = np.arange(c.start, c.stop) - spc // 2
    left = np.arange(c.start, c.stop)
    for name in ("leg_crank_power", "joint_angles", "activation", "tendon_force"):
        a = getattr(res, name)
        scale = np.abs(a[left, 1]).max()
        err = np.abs(a[right, 0] - a[left, 1]).max()
        # the legs start at different phases (TDC, BDC); after three cycles their transients
        # differ by well under 1 % of each signal's range
        assert err < 5e-3 * scale, name
    assert res.leg_mean_power[0] == pytest.approx(res.leg_mean_power[1], rel=1e-3)


def test_default_pedaling_is_physiological(sim90):
    res = sim90
    assert 200 < res.mean_crank_power < 2000
    c = res.cycle()
    q = np.degrees(res.joint_angles[c, 0])
    knee = -q[:, 1]
    # bike-fit norms (notes literature sec. 2.4): knee 32-42 deg at its most extended,
    # 107-113 deg at its most flexed; allow the model 10 deg either way
    assert 22 < knee.min() < 52 and 97 < knee.max() < 123
    assert q[:, 0].min() > 20 and q[:, 0].max() < 125
    assert -40 < q[:, 2].min() and q[:, 2].max() < 35


def test_rhs_structured_jacobian_entries(rider):
    """The analytic derivatives the arrow solver uses match finite differences of the RHS."""
    m = rider.core
    exc = Excitation.default().vector
    res = simulate(rider, Chainring.circular(), Excitation.default(), cadence_rpm=90, cycles=1,
                   samples_per_cycle=20)
    na = m.nact
    k = 7
    y = np.zeros(m.ny)
    y[0] = res.pedal_angle[k, 0] - math.radians(rider.pelvis_tilt_deg)
    y[1] = np.nan_to_num(0.0)
    y[2:2 + na] = res.activation[k, 0]
    y[2 + na:2 + 2 * na] = res.fiber_length[k, 0]
    args = (res.crank_angle[k], res.crank_velocity[k], 0.0, k / 20, exc)
    assert_structured_jacobian_entries(m, args, y)


def assert_structured_jacobian_entries(m, args, y):
    """The muscle entries of the arrow Jacobian at (args, y) against central differences of
    Model.leg_eval: d(slot')/da, d(slot')/d(slot) and d(beta_dd)/d(slot) for every actuator."""
    na = m.nact
    _, out = m.leg_eval(*args, y)
    for i in range(na):
        for col, key in ((2 + i, "dlmd_da"), (2 + na + i, "dlmd_dlm")):
            yp, ym = y.copy(), y.copy()
            h = 1e-7
            yp[col] += h
            ym[col] -= h
            fd = (m.leg_eval(*args, yp)[0][2 + na + i] - m.leg_eval(*args, ym)[0][2 + na + i]) / (2 * h)
            assert out[key][i] == pytest.approx(fd, rel=1e-4, abs=1e-4)
        # d(beta_dd)/d(lm_i) = (arm . g) dF/dlm / M_eff
        yp, ym = y.copy(), y.copy()
        yp[2 + na + i] += 1e-7
        ym[2 + na + i] -= 1e-7
        fd = (m.leg_eval(*args, yp)[0][1] - m.leg_eval(*args, ym)[0][1]) / 2e-7
        rho = out["arm"][i] @ np.array(out["g"])
        assert rho * out["dft_dlm"][i] / out["meff"] == pytest.approx(fd, rel=1e-4, abs=1e-3)


def test_arrow_and_dense_solvers_agree(rider):
    ring = paper_optimum(90)
    a = simulate(rider, ring, cadence_rpm=90, record=False, rtol=1e-7, atol=1e-8)
    b = simulate(rider, ring, cadence_rpm=90, record=False, rtol=1e-7, atol=1e-8,
                 linear_solver="dense")
    assert a.mean_crank_power == pytest.approx(b.mean_crank_power, rel=1e-4)


def test_crank_power_equals_torque_times_speed(sim90):
    res = sim90
    np.testing.assert_allclose(res.crank_power, res.crank_torque * res.crank_velocity,
                               rtol=1e-12)
    # mean power from the recorded series (Simpson on 100 samples) ~ the work integral
    c = res.cycle()
    from scipy.integrate import simpson

    p = simpson(res.crank_power[c], x=res.time[c]) / res.period
    assert p == pytest.approx(res.mean_crank_power, rel=2e-3)


# ---------------------------------------------------------------------- errors
def test_unreachable_seating_is_a_clear_error():
    r = Rider.default(hip_x=-0.3, hip_y=1.2)
    with pytest.raises(ValueError, match=r"no loop closure at the initial state"):
        simulate(r, Chainring.circular())


def test_bad_simulate_arguments(rider):
    ring = Chainring.circular()
    with pytest.raises(ValueError, match=r"cadence_rpm must be > 0, got 0"):
        simulate(rider, ring, cadence_rpm=0)
    with pytest.raises(ValueError, match=r"cycles must be >= 1, got 0"):
        simulate(rider, ring, cycles=0)
    with pytest.raises(TypeError, match=r"ring must be a chainopt.Chainring"):
        simulate(rider, "circle")
    with pytest.raises(ValueError, match=r"linear_solver must be one of"):
        simulate(rider, ring, linear_solver="klu")
    with pytest.raises(ValueError, match=r"tau_act must be > 0"):
        rider.with_(tau_act=0.0)
    with pytest.raises(ValueError, match=r"passive must be one of"):
        rider.with_(passive="stiff")


def test_integration_failure_says_where_and_why(rider):
    """Without muscles and passive moments the foot falls freely until the leg reaches its
    straight, singular pose: CVODE fails, and the error names the time, crank angle and cause."""
    r = rider.with_(muscles_on=False, passive_on=False)
    with pytest.raises(chainopt.IntegrationError) as info:
        simulate(r, Chainring.circular(), cadence_rpm=90, cycles=4)
    err = info.value
    assert 0 < err.time < 4 * 60 / 90 and np.isfinite(err.crank_angle)
    assert "CVODE failed at t =" in str(err) and "crank angle" in str(err)
    assert "leg" in str(err)


def test_rider_pickles_for_process_pools(rider):
    import pickle

    rider.core  # build the C model, which itself does not pickle
    r2 = pickle.loads(pickle.dumps(rider))
    q = np.radians([60.0, -70.0, 5.0])
    np.testing.assert_array_equal(r2.moment_arms(q), rider.moment_arms(q))


def test_stats_report_the_c_heap_of_an_integration():
    """workspace_bytes: CVODE's own count plus chainopt's allocations, per leg; the dense
    Newton matrix (49 x 49 doubles, and CVODE's saved copy) costs more than the arrow one."""
    rider = chainopt.Rider.default()
    ws = {}
    for solver in ("arrow", "dense"):
        st = chainopt.simulate(rider, chainopt.Chainring.circular(), cycles=1, record=False,
                               linear_solver=solver).stats
        assert st["crank_table_bytes"] > 0
        ws[solver] = max(st["workspace_bytes"])
    ny = rider.core.ny
    assert ws["arrow"] > 10 * 8 * ny                       # at least CVODE's history vectors
    assert ws["dense"] - ws["arrow"] > 2 * 8 * ny * ny - 8 * 8 * ny  # two dense matrices
