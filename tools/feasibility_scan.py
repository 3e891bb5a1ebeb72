"""Where random designs of the 45-variable box can be simulated, and what shrinks the waste.

Samples designs of ``DesignSpace("free")`` (seeded) at 60, 90 and 120 rpm and simulates each one
as the optimizers do (``_core.simulate_batch``, threads=1, 4 cycles, chainline, rtol = atol =
1e-5), one design per call so that each gets its own CPU time.  Stages:

1. uniform samples of the box; the same excitations again on the circular ring (paired), to
   separate ring from excitation causes;
2. every failed uniform design once more through ``chainopt.simulate`` for the message, the
   failing leg, the time and the leg's crank angle of the failure;
3. what decides feasibility: failure share by quintile of every variable, a depth-2 decision tree
   on the raw variables, a logistic regression on the mean excitation of each group over the
   failure window (cycle fraction 0.25-2/3, crank 90-240 deg on a circle), and a one-line index
   M = u(SOL) + u(GAS) - u(VAS) - u(GMAX) (window means);
4. candidate remedies, fresh samples each: Gaussian starts around the default design
   (x0 + N(0, s (hi - lo)), clipped) for s = 0.1 and 0.25, a lower bound 0.5 on the amplitudes of
   SOL and GAS, a box on SOL and GAS (amplitude, centre, width), and uniform samples screened
   by M > t (rejection before simulation);
5. the committed optima (docs/reproduce/checkpoints): whether each remedy keeps them, and
   perturbations x* + N(0, s (hi - lo)), s = 0.01 and 0.03, of the circular and free-ring optima
   at their cadence: how many near-optimal ones (within 5 % of the optimum) each remedy cuts off.

Prints the tables of docs/feasibility.md, writes a JSON summary and the figure
docs/figures/feasibility_scan.png.  Results are cached in an .npz file so that a re-run only
redoes the analysis (--fresh simulates again).  Measured: 614 s of CPU in the simulate_batch
calls, 1082 s of wall time on a shared 2-core machine; the analysis alone takes seconds.

    python tools/feasibility_scan.py [--n 400] [--n-remedy 150] [--cache feasibility_scan.npz]
"""
import argparse
import glob
import json
import math
import time
from pathlib import Path

import numpy as np

from chainopt import ChainoptError, DesignSpace, Excitation, GROUPS, Rider, _core, simulate
from chainopt.excitation import pattern

REPO = Path(__file__).resolve().parents[1]
CADENCES = (60.0, 90.0, 120.0)
SIM = dict(cycles=4, mode="chainline", rtol=1e-5, atol=1e-5)
#: failure window in cycle fractions of the leg's own cycle (crank 90-240 deg on a circle)
WINDOW = (0.25, 2.0 / 3.0)
PARAMS = ("A", "mu", "sigma", "n")
GI = {g: i for i, g in enumerate(GROUPS)}
#: candidate bounds (raw design-vector values; mu in the search interval [-0.25, 1.25])
A_BOUND = {("SOL", "A"): (0.5, 1.0), ("GAS", "A"): (0.5, 1.0)}
ANKLE_BOX = {("SOL", "A"): (0.5, 1.0), ("GAS", "A"): (0.5, 1.0),
             ("SOL", "mu"): (0.05, 0.6), ("GAS", "mu"): (0.1, 0.75),
             ("SOL", "sigma"): (0.08, 0.5), ("GAS", "sigma"): (0.08, 0.5)}
NEAR_OPT = 0.05  # near-optimal: within 5 % of the optimum's power
PERTURB = (0.01, 0.03)  # perturbations of the optima, fractions of each range
N_PERTURB = 8  # per optimum and scale


def idx(g, p):
    return 4 * GI[g] + PARAMS.index(p)


def box(space, spec):
    lo, hi = space.lower.copy(), space.upper.copy()
    for (g, p), (a, b) in spec.items():
        lo[idx(g, p)], hi[idx(g, p)] = a, b
    return lo, hi


def inside(X, spec):
    X = np.atleast_2d(X)
    ok = np.ones(len(X), bool)
    for (g, p), (a, b) in spec.items():
        ok &= (X[:, idx(g, p)] >= a - 1e-12) & (X[:, idx(g, p)] <= b + 1e-12)
    return ok


# ------------------------------------------------------------------ features
_PH = (np.arange(240) + 0.5) / 240


def window_means(X):
    """(m, 10) mean excitation of each group over WINDOW (eq. 1 on a phase grid)."""
    P = np.atleast_2d(X)[:, :40].reshape(-1, 10, 4)
    ph = _PH[(_PH >= WINDOW[0]) & (_PH < WINDOW[1])]
    u = pattern(ph[None, None, :], P[:, :, 0, None], P[:, :, 1, None], P[:, :, 2, None],
                P[:, :, 3, None])
    return u.mean(axis=2)


def index_m(X):
    U = window_means(X)
    return U[:, GI["SOL"]] + U[:, GI["GAS"]] - U[:, GI["VAS"]] - U[:, GI["GMAX"]]


def wrapped(X):
    X = np.array(np.atleast_2d(X), float)
    X[:, 1:40:4] = np.mod(X[:, 1:40:4], 1.0)
    return X


# ------------------------------------------------------------------ simulation
def run(rider, space, X, cadence):
    """status, power [W], CPU and wall seconds of each design (one simulate_batch call each)."""
    m = len(X)
    st, pw, cpu, wall = np.zeros(m, int), np.full(m, np.nan), np.zeros(m), np.zeros(m)
    for i, x in enumerate(X):
        rings = np.array([space.ring_params(x)])
        excs = np.array([space.exc_vector(x)])
        c0, w0 = time.process_time(), time.perf_counter()
        p, s = _core.simulate_batch(rider.core, rings, excs, cadence, threads=1, **SIM)
        cpu[i], wall[i] = time.process_time() - c0, time.perf_counter() - w0
        st[i] = int(s[0])
        pw[i] = float(p[0]) if s[0] == 0 else np.nan
    return st, pw, cpu, wall


def locate(rider, space, X, cadence):
    """(kind code, leg, t / period, leg crank angle [deg]) of each failing design."""
    kinds = ("cannot reach the pedal", "knee would flex", "singular", "step limit", "")
    out = np.full((len(X), 4), np.nan)
    T = 60.0 / cadence
    for i, x in enumerate(X):
        exc, ring = space.decode(x)
        try:
            simulate(rider, ring, exc, cadence, record=False, **SIM)
            out[i] = (-1, np.nan, np.nan, np.nan)  # no failure this time
        except ChainoptError as e:
            msg = str(e)
            k = next(j for j, s in enumerate(kinds) if s in msg)
            leg = 1 if msg.startswith("left") else 0
            t, th = getattr(e, "time", np.nan), getattr(e, "crank_angle", np.nan)
            out[i] = (k, leg, t / T, math.degrees(th) % 360.0)
    return out, kinds


# ------------------------------------------------------------------ statistics
def logistic(F, y, lam=1e-2, iters=60):
    """L2-regularized logistic regression by Newton steps on standardized features; returns
    (weights incl. intercept, mean, sd)."""
    mu, sd = F.mean(0), F.std(0)
    Z = np.c_[np.ones(len(F)), (F - mu) / sd]
    w = np.zeros(Z.shape[1])
    R = lam * np.diag(np.r_[0.0, np.ones(Z.shape[1] - 1)])
    for _ in range(iters):
        p = 1.0 / (1.0 + np.exp(-Z @ w))
        H = (Z * (p * (1 - p))[:, None]).T @ Z + R
        w = w - np.linalg.solve(H, Z.T @ (p - y) + R @ w)
    return w, mu, sd


def logistic_cv(F, y, k=5):
    acc = []
    fold = np.arange(len(y)) % k
    for f in range(k):
        te = fold == f
        w, mu, sd = logistic(F[~te], y[~te])
        z = np.c_[np.ones(te.sum()), (F[te] - mu) / sd] @ w
        acc.append(np.mean((z > 0) == (y[te] > 0.5)))
    return float(np.mean(acc))


def gini(y):
    if len(y) == 0:
        return 0.0
    p = y.mean()
    return 2 * p * (1 - p)


def best_split(X, y, names, min_leaf=None):
    min_leaf = min_leaf or max(3, len(y) // 40)
    best = (gini(y), None, None)
    for j in range(X.shape[1]):
        v = X[:, j]
        for t in np.quantile(v, np.linspace(0.05, 0.95, 37)):
            L = v <= t
            if L.sum() < min_leaf or (~L).sum() < min_leaf:
                continue
            g = (L.mean() * gini(y[L]) + (~L).mean() * gini(y[~L]))
            if g < best[0]:
                best = (g, j, float(t))
    return best


def tree2(X, y, names):
    """Depth-2 classification tree (Gini); returns a list of leaf descriptions."""
    _, j, t = best_split(X, y, names)
    if j is None:
        return "no split", [], float(max(y.mean(), 1 - y.mean()))
    leaves = []
    root = f"{names[j]} <= {t:.3g}"
    for side, mask in (("<=", X[:, j] <= t), (">", X[:, j] > t)):
        _, j2, t2 = best_split(X[mask], y[mask], names)
        if j2 is None:
            leaves.append(dict(rule=f"{names[j]} {side} {t:.3g}", n=int(mask.sum()),
                               fail=float(y[mask].mean())))
            continue
        for s2, m2 in (("<=", X[mask][:, j2] <= t2), (">", X[mask][:, j2] > t2)):
            yy = y[mask][m2]
            leaves.append(dict(rule=f"{names[j]} {side} {t:.3g} and {names[j2]} {s2} {t2:.3g}",
                               n=int(len(yy)), fail=float(yy.mean())))
    acc = sum(max(lf["fail"], 1 - lf["fail"]) * lf["n"] for lf in leaves) / len(y)
    return root, leaves, float(acc)


# ------------------------------------------------------------------ optima
def load_optima(space):
    """Design vectors (free-ring layout) of the committed optima: list of dicts."""
    out = []
    for f in sorted(glob.glob(str(REPO / "docs" / "reproduce" / "checkpoints" / "*.json"))):
        d = json.load(open(f, encoding="utf-8"))
        name = Path(f).stem
        for arm in ("circular_first", "circular", "free"):
            x = np.array(d[arm]["x"], float)
            if len(x) == 40:
                x = np.r_[x, 1.0, 1.0, 1.0, 1.0, 0.0]  # the 42-tooth circle in the free layout
            out.append(dict(study=name, arm=arm, cadence=float(d["cadence_rpm"]), x=x,
                            power=float(d[arm]["mean_crank_power"]),
                            nominal=name.startswith("ring-")))
    return out


# ------------------------------------------------------------------ main
def simulate_all(args, rider, space, optima):
    cache = {}
    x0 = space.circle_start()
    w = space.upper - space.lower
    t_start = time.perf_counter()
    for ci, cad in enumerate(CADENCES):
        rng = np.random.default_rng(1000 + ci)
        c = int(cad)
        X = rng.uniform(space.lower, space.upper, size=(args.n, space.n))
        cache[f"uniform_{c}_X"] = X
        for k, v in zip(("st", "p", "cpu", "wall"), run(rider, space, X, cad)):
            cache[f"uniform_{c}_{k}"] = v
        Xc = X.copy()
        Xc[:, 40:] = x0[40:]  # the same excitations on the circle
        cache[f"circle_{c}_X"] = Xc
        for k, v in zip(("st", "p", "cpu", "wall"), run(rider, space, Xc, cad)):
            cache[f"circle_{c}_{k}"] = v
        bad = cache[f"uniform_{c}_st"] != 0
        loc, _ = locate(rider, space, X[bad], cad)
        cache[f"uniform_{c}_loc"] = loc
        print(f"  {c} rpm uniform + circle + failure location: "
              f"{time.perf_counter() - t_start:.0f} s", flush=True)
    # the screen threshold from the uniform samples (all cadences pooled)
    t_screen = screen_threshold(cache, optima)
    cache["screen_threshold"] = np.array(t_screen)
    n = args.n_remedy
    for ci, cad in enumerate(CADENCES):
        c = int(cad)
        rng = np.random.default_rng(2000 + ci)
        schemes = {
            "gauss0.1": np.clip(x0 + rng.normal(0, 0.1, (n, space.n)) * w, space.lower,
                                space.upper),
            "gauss0.25": np.clip(x0 + rng.normal(0, 0.25, (n, space.n)) * w, space.lower,
                                 space.upper),
            "Abound": rng.uniform(*box(space, A_BOUND), size=(n, space.n)),
            "anklebox": rng.uniform(*box(space, ANKLE_BOX), size=(n, space.n)),
        }
        acc = []
        while len(acc) < n:
            Y = rng.uniform(space.lower, space.upper, size=(4 * n, space.n))
            acc.extend(Y[index_m(Y) > t_screen])
        schemes["screen"] = np.array(acc[:n])
        for name, X in schemes.items():
            cache[f"{name}_{c}_X"] = X
            for k, v in zip(("st", "p", "cpu", "wall"), run(rider, space, X, cad)):
                cache[f"{name}_{c}_{k}"] = v
        print(f"  {c} rpm remedies: {time.perf_counter() - t_start:.0f} s", flush=True)
    # optima and their perturbations
    rng = np.random.default_rng(3000)
    for k, o in enumerate(optima):
        if not o["nominal"]:
            continue
        st, p, _, _ = run(rider, space, o["x"][None, :], o["cadence"])
        cache[f"opt_{k}_p"] = np.where(st == 0, p, np.nan)
        if o["arm"] in ("circular", "free"):
            Xp = np.concatenate([np.clip(o["x"] + rng.normal(0, s, (args.n_perturb, space.n)) * w,
                                         space.lower, space.upper) for s in PERTURB])
            cache[f"pert_{k}_X"] = Xp
            cache[f"pert_{k}_scale"] = np.repeat(PERTURB, args.n_perturb)
            for kk, v in zip(("st", "p", "cpu", "wall"), run(rider, space, Xp, o["cadence"])):
                cache[f"pert_{k}_{kk}"] = v
            bad = cache[f"pert_{k}_st"] != 0
            cache[f"pert_{k}_loc"] = locate(rider, space, Xp[bad], o["cadence"])[0]
    print(f"  optima and perturbations: {time.perf_counter() - t_start:.0f} s", flush=True)
    cache["wall_total"] = np.array(time.perf_counter() - t_start)
    return cache


def screen_threshold(cache, optima):
    """The M threshold that classifies the pooled uniform samples best, on a 0.05 grid, and at
    most the least M of the nominal optima minus 0.1."""
    M = np.concatenate([index_m(cache[f"uniform_{int(c)}_X"]) for c in CADENCES])
    ok = np.concatenate([cache[f"uniform_{int(c)}_st"] == 0 for c in CADENCES])
    grid = np.round(np.arange(-1.0, 1.5001, 0.05), 2)
    acc = [np.mean((M > t) == ok) for t in grid]
    t = float(grid[int(np.argmax(acc))])
    m_opt = float(min(index_m(o["x"])[0] for o in optima))
    return min(t, math.floor((m_opt - 0.1) * 20) / 20)


def reach_margin(rider):
    """The foot angles at which the leg reaches the pedal (0.5-deg grid) at crank angles
    90-240 deg, beside the foot and ankle angles of the default design on the circle at 90 rpm."""
    from chainopt import Chainring

    res = simulate(rider, Chainring.circular(), Excitation.default(), 90.0, **SIM)
    c = res.cycle()
    th = np.degrees(res.crank_angle[c]) % 360.0
    betas = np.arange(-120.0, 120.01, 0.5)
    rows = []
    for cr in range(90, 241, 30):
        q = np.array([rider.joint_angles(math.radians(cr), math.radians(b)) for b in betas])
        okb = betas[~np.isnan(q[:, 0])]
        k = int(np.argmin(np.abs(th - cr)))
        hi = float(okb.max())
        q_hi = q[betas == hi][0]
        rows.append(dict(crank_deg=cr, foot_max_deg=hi, foot_min_deg=float(okb.min()),
                         ankle_at_foot_max_deg=float(np.degrees(q_hi[2])),
                         default_foot_deg=float(np.degrees(res.pedal_angle[c][k, 0])),
                         default_ankle_deg=float(np.degrees(res.joint_angles[c][k, 0, 2]))))
    return rows


def frac(st):
    return float(np.mean(st == 0))


def analyse(cache, space, optima, args, rider):
    S = {}
    names = space.names
    print("\n## Feasible fraction (status 0) per scheme and cadence")
    schemes = [("uniform", "uniform box, free ring"),
               ("circle", "uniform excitations, circular ring (paired)"),
               ("gauss0.1", "default + N(0, 0.1 range)"),
               ("gauss0.25", "default + N(0, 0.25 range)"),
               ("Abound", "SOL.A, GAS.A >= 0.5"),
               ("anklebox", "SOL/GAS box (A, mu, sigma)"),
               ("screen", f"uniform, screened M > {float(cache['screen_threshold']):g}")]
    print("| scheme | n | " + " | ".join(f"{int(c)} rpm" for c in CADENCES)
          + " | CPU s per design (ok / failed) | best W | median W of feasible |")
    print("|---|---|" + "---|" * len(CADENCES) + "---|---|---|")
    S["fractions"] = {}
    for key, label in schemes:
        fr, cpu_ok, cpu_bad, best, med = [], [], [], [], []
        for c in CADENCES:
            st = cache[f"{key}_{int(c)}_st"]
            fr.append(frac(st))
            cpu = cache[f"{key}_{int(c)}_cpu"]
            cpu_ok.extend(cpu[st == 0])
            cpu_bad.extend(cpu[st != 0])
            p = cache[f"{key}_{int(c)}_p"]
            best.append(np.nanmax(p) if np.any(st == 0) else np.nan)
            med.append(np.nanmedian(p) if np.any(st == 0) else np.nan)
        n = len(cache[f"{key}_{int(CADENCES[0])}_st"])
        se = [math.sqrt(f * (1 - f) / n) for f in fr]
        S["fractions"][key] = dict(label=label, n=n, feasible=fr, se=se,
                                   cpu_ok=float(np.mean(cpu_ok)) if cpu_ok else None,
                                   cpu_failed=float(np.mean(cpu_bad)) if cpu_bad else None,
                                   best_W=best, median_W=med)
        print(f"| {label} | {n} | " + " | ".join(f"{f:.2f} ± {s:.2f}" for f, s in zip(fr, se))
              + f" | {np.mean(cpu_ok):.3f} / {np.mean(cpu_bad) if cpu_bad else math.nan:.3f} | "
              + " / ".join(f"{b:.0f}" for b in best) + " | "
              + " / ".join(f"{m:.0f}" for m in med) + " |")
    for c in CADENCES:  # share of uniform designs that pass the screen
        S.setdefault("screen_acceptance", {})[int(c)] = float(np.mean(
            index_m(cache[f"uniform_{int(c)}_X"]) > float(cache["screen_threshold"])))
    print("screen acceptance (uniform proposals passing M > t): "
          + ", ".join(f"{int(c)} rpm {v:.3f}" for c, v in S["screen_acceptance"].items()))

    # waste in CPU: share of the uniform scan's CPU spent on failures
    cpu_all = np.concatenate([cache[f"uniform_{int(c)}_cpu"] for c in CADENCES])
    st_all = np.concatenate([cache[f"uniform_{int(c)}_st"] for c in CADENCES])
    S["uniform_cpu_share_failed"] = float(cpu_all[st_all != 0].sum() / cpu_all.sum())
    print(f"uniform: {np.mean(st_all != 0):.3f} of designs fail, using "
          f"{S['uniform_cpu_share_failed']:.3f} of the CPU time")

    # paired ring vs excitation
    print("\n## Ring or excitation (paired: same excitation, random ring vs circle)")
    S["paired"] = {}
    for c in CADENCES:
        a = cache[f"uniform_{int(c)}_st"] == 0
        b = cache[f"circle_{int(c)}_st"] == 0
        d = dict(both_fail=int(np.sum(~a & ~b)), ring_only_fails=int(np.sum(~a & b)),
                 circle_only_fails=int(np.sum(a & ~b)), both_ok=int(np.sum(a & b)))
        S["paired"][int(c)] = d
        print(f"{int(c)} rpm: {d}")

    # where and when
    print("\n## Where the failures happen (every failed uniform design re-run by simulate)")
    S["location"] = {}
    for c in CADENCES:
        loc = cache[f"uniform_{int(c)}_loc"]
        good = loc[:, 0] >= 0
        kinds = {k: int(np.sum(loc[good, 0] == i)) for i, k in
                 enumerate(("reach", "knee fold", "singular", "step limit", "other"))}
        cyc = np.floor(loc[good, 2])
        ang = loc[good, 3]
        q = np.percentile(ang, [5, 25, 50, 75, 95])
        d = dict(n=int(len(loc)), reproduced=int(good.sum()), kinds=kinds,
                 right_leg=int(np.sum(loc[good, 1] == 0)),
                 first_cycle=int(np.sum(cyc == 0)), angle_pct_5_25_50_75_95=q.round(1).tolist())
        S["location"][int(c)] = d
        print(f"{int(c)} rpm: {d}")

    print("\n## Reach of the leg (foot angle in the world, + toe up; ankle + dorsiflexion) "
          "against the default design at 90 rpm")
    S["reach"] = reach_margin(rider)
    for r in S["reach"]:
        print("  " + ", ".join(f"{k} {v:.1f}" for k, v in r.items()))

    # deciding variables: quintiles of raw variables (pooled)
    Xall = wrapped(np.concatenate([cache[f"uniform_{int(c)}_X"] for c in CADENCES]))
    fail = (st_all != 0).astype(float)
    print("\n## Failure share by quintile of each raw variable (3 cadences pooled, "
          f"n = {len(fail)}); largest spreads")
    rows = []
    for j, nm in enumerate(names):
        q = np.quantile(Xall[:, j], np.linspace(0, 1, 6))
        b = np.clip(np.searchsorted(q, Xall[:, j], side="right") - 1, 0, 4)
        sh = [float(fail[b == k].mean()) for k in range(5)]
        rows.append((max(sh) - min(sh), nm, sh))
    rows.sort(reverse=True)
    S["quintiles"] = [dict(var=r[1], share=r[2]) for r in rows]
    for r in rows[:10]:
        print(f"  {r[1]:14s} " + " ".join(f"{v:.2f}" for v in r[2]))
    ring_rows = [r for r in rows if r[1].startswith("ring.")]
    print("  ring variables: " + "; ".join(f"{r[1]} {min(r[2]):.2f}-{max(r[2]):.2f}"
                                           for r in ring_rows))
    root, leaves, tacc = tree2(Xall, fail, names)
    S["tree"] = dict(root=root, leaves=leaves, accuracy=tacc)
    print(f"\ndepth-2 tree on the raw variables (training accuracy {tacc:.3f}, base rate "
          f"{max(fail.mean(), 1 - fail.mean()):.3f}):")
    for lf in leaves:
        print(f"  {lf['rule']}: n = {lf['n']}, fail {lf['fail']:.2f}")

    # logistic regression on window means
    print(f"\n## Logistic regression of failure on the window-mean excitations "
          f"(cycle fraction {WINDOW[0]:.3g}-{WINDOW[1]:.3g}), standardized coefficients")
    S["logistic"] = {}
    for c in CADENCES + ("pooled",):
        if c == "pooled":
            F, y = window_means(Xall), fail
        else:
            F = window_means(cache[f"uniform_{int(c)}_X"])
            y = (cache[f"uniform_{int(c)}_st"] != 0).astype(float)
        w, _, _ = logistic(F, y)
        cv = logistic_cv(F, y)
        base = max(y.mean(), 1 - y.mean())
        key = c if c == "pooled" else int(c)
        S["logistic"][key] = dict(coef=dict(zip(GROUPS, w[1:].round(2).tolist())), cv=cv,
                                  base=float(base))
        print(f"  {key}: 5-fold CV accuracy {cv:.3f} (base {base:.3f}); "
              + ", ".join(f"{g} {v:+.2f}" for g, v in zip(GROUPS, w[1:])))
    F = np.c_[window_means(Xall), Xall[:, 40:]]
    S["logistic_with_ring_cv"] = logistic_cv(F, fail)
    print(f"  pooled with the 5 ring variables added: CV accuracy "
          f"{S['logistic_with_ring_cv']:.3f}")
    M = index_m(Xall)
    grid = np.round(np.arange(-1.0, 1.5001, 0.05), 2)
    acc = np.array([np.mean((M > t) == (fail == 0)) for t in grid])
    S["index_M"] = dict(best_threshold=float(grid[acc.argmax()]), accuracy=float(acc.max()),
                        screen_threshold=float(cache["screen_threshold"]))
    print(f"  index M = u(SOL)+u(GAS)-u(VAS)-u(GMAX): feasible iff M > "
          f"{grid[acc.argmax()]:g} classifies {acc.max():.3f} of the uniform designs")
    for lo_, hi_ in ((-9, 0), (0, 0.25), (0.25, 0.5), (0.5, 9)):
        m = (M > lo_) & (M <= hi_)
        print(f"    M in ({lo_:g}, {hi_:g}]: n = {m.sum()}, feasible {np.mean(fail[m] == 0):.2f}")

    # optima
    print("\n## Committed optima (docs/reproduce/checkpoints)")
    X_opt = np.array([o["x"] for o in optima])
    nom = np.array([o["nominal"] for o in optima])
    M_opt = index_m(X_opt)
    S["optima"] = dict(n=len(optima), nominal=int(nom.sum()),
                       in_Abound=int(inside(X_opt, A_BOUND).sum()),
                       in_anklebox=int(inside(X_opt, ANKLE_BOX).sum()),
                       M_min=float(M_opt.min()), M_min_nominal=float(M_opt[nom].min()),
                       pass_screen=int(np.sum(M_opt > float(cache["screen_threshold"]))))
    z_opt = (X_opt - space.lower) / (space.upper - space.lower)
    z0 = (space.circle_start() - space.lower) / (space.upper - space.lower)
    dz = np.abs(z_opt - z0)
    S["optima"]["dist_from_default"] = dict(
        median=float(np.median(dz)), share_gt_0p2=float(np.mean(dz > 0.2)),
        share_gt_0p5=float(np.mean(dz > 0.5)),
        n_exponent_median=float(np.median(dz[:, 3:40:4])))
    ranges = {}
    for g in ("SOL", "GAS", "TA", "VAS", "GMAX"):
        for p in ("A", "mu", "sigma"):
            v = X_opt[:, idx(g, p)]
            ranges[f"{g}.{p}"] = (float(v.min()), float(v.max()))
    S["optima"]["ranges"] = ranges
    print(json.dumps(S["optima"], indent=1))
    resim = [(o, float(cache[f"opt_{k}_p"][0])) for k, o in enumerate(optima)
             if f"opt_{k}_p" in cache]
    S["optima"]["resimulated_feasible"] = int(sum(np.isfinite(p) for _, p in resim))
    print(f"  nominal optima re-simulated at rtol 1e-5: {S['optima']['resimulated_feasible']} "
          f"of {len(resim)} feasible")

    # perturbations of the optima
    Xp, stp, pp, ref, sc, locp = [], [], [], [], [], []
    for k, o in enumerate(optima):
        if f"pert_{k}_X" not in cache:
            continue
        sc.append(cache[f"pert_{k}_scale"])
        locp.append(cache[f"pert_{k}_loc"])
        Xp.append(cache[f"pert_{k}_X"])
        stp.append(cache[f"pert_{k}_st"])
        pp.append(cache[f"pert_{k}_p"])
        ref.append(np.full(len(cache[f"pert_{k}_st"]), float(cache[f"opt_{k}_p"][0])))
    Xp, stp, pp, ref, sc, locp = map(np.concatenate, (Xp, stp, pp, ref, sc, locp))
    tscr = float(cache["screen_threshold"])
    S["perturb"] = {}
    print(f"\n## Perturbations x* + N(0, s range) of the 18 circular/free optima, at their "
          f"cadence; near-optimal: within {NEAR_OPT:.0%} of the optimum")
    for s in PERTURB:
        m = sc == s
        near = m & (stp == 0) & (pp >= (1 - NEAR_OPT) * ref)
        rel = (pp[m & (stp == 0)] / ref[m & (stp == 0)] - 1)
        d = dict(n=int(m.sum()), feasible=frac(stp[m]), near_optimal=int(near.sum()),
                 median_power_change=float(np.median(rel)),
                 near_cut_Abound=int(np.sum(near & ~inside(Xp, A_BOUND))),
                 near_cut_anklebox=int(np.sum(near & ~inside(Xp, ANKLE_BOX))),
                 near_cut_screen=int(np.sum(near & ~(index_m(Xp) > tscr))),
                 feasible_cut_anklebox=int(np.sum(m & (stp == 0) & ~inside(Xp, ANKLE_BOX))))
        S["perturb"][str(s)] = d
        print(f"  s = {s}: " + json.dumps(d))
    g = locp[:, 0] >= 0
    S["perturb_failures"] = dict(
        n=int(len(locp)), reach=int(np.sum(locp[g, 0] == 0)),
        other=int(np.sum(locp[g, 0] > 0)),
        first_cycle=int(np.sum(np.floor(locp[g, 2]) == 0)),
        angle_pct_5_50_95=np.percentile(locp[g, 3], [5, 50, 95]).round(1).tolist()
        if g.any() else [])
    print("  their failures: " + json.dumps(S["perturb_failures"]))
    S["wall_time_simulations_s"] = float(cache["wall_total"])
    S["cpu_simulations_s"] = float(sum(v.sum() for k, v in cache.items() if k.endswith("_cpu")))
    print(f"\nsimulation stages: {S['wall_time_simulations_s']:.0f} s wall, "
          f"{S['cpu_simulations_s']:.0f} s CPU in the simulate_batch calls")
    return S, (Xall, fail, M, M_opt, nom, X_opt)


def figure(cache, S, extra, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    Xall, fail, M, M_opt, nom, extra_opt = extra
    fig, ax = plt.subplots(2, 2, figsize=(12, 9))
    a = ax[0, 0]
    keys = list(S["fractions"])
    wdt = 0.25
    for ci, c in enumerate(CADENCES):
        fr = [S["fractions"][k]["feasible"][ci] for k in keys]
        se = [S["fractions"][k]["se"][ci] for k in keys]
        a.bar(np.arange(len(keys)) + (ci - 1) * wdt, fr, wdt, yerr=se, capsize=2,
              label=f"{int(c)} rpm")
    a.set_xticks(np.arange(len(keys)))
    short = {"uniform": "uniform\nfree ring", "circle": "uniform exc.\ncircle",
             "gauss0.1": "default\n+N(0, 0.1)", "gauss0.25": "default\n+N(0, 0.25)",
             "Abound": "SOL.A, GAS.A\n>= 0.5", "anklebox": "SOL/GAS\nbox",
             "screen": f"screen\nM > {S['index_M']['screen_threshold']:g}"}
    a.set_xticklabels([short[k] for k in keys], fontsize=8)
    a.set_ylabel("feasible fraction")
    a.set_ylim(0, 1)
    a.legend(fontsize=8)
    a.set_title("(a) feasible fraction per sampling scheme")

    a = ax[0, 1]
    for c in CADENCES:
        loc = cache[f"uniform_{int(c)}_loc"]
        g = loc[:, 0] >= 0
        a.hist(loc[g, 3], bins=np.arange(0, 361, 15), histtype="step", lw=1.5,
               label=f"{int(c)} rpm (n = {g.sum()})")
    a.set_xlabel("crank angle of the failing leg at the failure [deg, 0 = its TDC]")
    a.set_ylabel("failed uniform designs")
    a.set_xticks(range(0, 361, 45))
    a.legend(fontsize=8)
    a.set_title("(b) where the uniform designs fail")

    a = ax[1, 0]
    U = window_means(Xall)
    pf = U[:, GI["SOL"]] + U[:, GI["GAS"]]
    ke = U[:, GI["VAS"]] + U[:, GI["GMAX"]]
    a.scatter(ke[fail == 1], pf[fail == 1], s=5, c="tab:red", alpha=0.5, label="fails")
    a.scatter(ke[fail == 0], pf[fail == 0], s=5, c="tab:blue", alpha=0.6, label="simulates")
    X_opt = extra_opt
    Uo = window_means(X_opt)
    a.scatter(Uo[:, GI["VAS"]] + Uo[:, GI["GMAX"]], Uo[:, GI["SOL"]] + Uo[:, GI["GAS"]],
              marker="*", s=80, c="k", label="committed optima")
    t = S["index_M"]["best_threshold"]
    xx = np.linspace(0, 2, 10)
    a.plot(xx, xx + t, "k--", lw=1, label=f"M = {t:g}")
    a.set_xlim(0, 2)
    a.set_ylim(0, 2)
    a.set_xlabel("mean excitation VAS + GMAX, cycle fraction 0.25-0.67")
    a.set_ylabel("mean excitation SOL + GAS, cycle fraction 0.25-0.67")
    a.legend(fontsize=8, loc="lower right")
    a.set_title("(c) uniform designs, 3 cadences")

    a = ax[1, 1]
    for ci, c in enumerate(CADENCES):
        coef = S["logistic"][int(c)]["coef"]
        a.bar(np.arange(10) + (ci - 1) * wdt, [coef[g] for g in GROUPS], wdt,
              label=f"{int(c)} rpm (CV acc. {S['logistic'][int(c)]['cv']:.2f})")
    a.axhline(0, color="k", lw=0.5)
    a.set_xticks(np.arange(10))
    a.set_xticklabels(GROUPS)
    a.set_ylabel("standardized coefficient (> 0: more failures)")
    a.legend(fontsize=8)
    a.set_title("(d) logistic regression on window-mean excitations")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"figure: {Path(path).relative_to(REPO) if Path(path).is_relative_to(REPO) else path}")



def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=400, help="uniform designs per cadence")
    ap.add_argument("--n-remedy", type=int, default=150, help="designs per remedy and cadence")
    ap.add_argument("--n-perturb", type=int, default=N_PERTURB,
                    help="perturbations of each circular/free optimum")
    ap.add_argument("--cache", default="feasibility_scan.npz")
    ap.add_argument("--out", default="feasibility_scan.json")
    ap.add_argument("--figure", default=str(REPO / "docs" / "figures" / "feasibility_scan.png"))
    ap.add_argument("--fresh", action="store_true", help="simulate again even if cached")
    args = ap.parse_args()
    rider = Rider.default()
    space = DesignSpace("free")
    optima = load_optima(space)
    cp = Path(args.cache)
    if cp.exists() and not args.fresh:
        cache = dict(np.load(cp))
        print(f"simulations from the cache {cp.name}")
    else:
        print("simulating ...", flush=True)
        cache = simulate_all(args, rider, space, optima)
        np.savez_compressed(cp, **cache)
        print(f"simulation stages: {time.process_time():.0f} s of process CPU", flush=True)
    S, extra = analyse(cache, space, optima, args, rider)
    with open(args.out, "w", encoding="utf-8") as fh:
        json.dump(S, fh, indent=1, default=float)
    figure(cache, S, extra, args.figure)


if __name__ == "__main__":
    main()
