#!/bin/sh
# Run short simulations and every other entry point of chainopt._core (good and rejected input,
# failing integrations, threads) under valgrind memcheck; fail on any memory error and on any
# "definitely lost" or "indirectly lost" block allocated by chainopt code (the extension, the
# core or SUNDIALS called from it).  Leaks of the interpreter itself at exit are reported in the
# summary but not counted.
#
#   sh tools/valgrind_check.sh            (PYTHON=... to choose the interpreter; chainopt must be
#                                          installed in it)
#
# CPython's small-object allocator is bypassed (PYTHONMALLOC=malloc) so memcheck sees every
# allocation; tools/valgrind-python.supp suppresses the interpreter's known false positives.
set -eu
PYTHON=${PYTHON:-python3}
HERE=$(cd "$(dirname "$0")" && pwd)
VALGRIND=${VALGRIND:-valgrind}
command -v "$VALGRIND" >/dev/null 2>&1 || { echo "valgrind_check: valgrind not found" >&2; exit 2; }
WORK=$(mktemp -d -t chainopt-valgrind.XXXXXX)
trap 'rm -rf "$WORK"' EXIT INT TERM

cat > "$WORK/drive.py" <<'EOF'
import numpy as np

import chainopt
from chainopt import _core

rider = chainopt.Rider.default()
spec = rider.spec()
exc = chainopt.Excitation.default().vector
ring = chainopt.paper_optimum(90).params
rejected = 0


def rejects(fn, *args, **kw):
    global rejected
    try:
        fn(*args, **kw)
    except (TypeError, ValueError, IndexError, KeyError, _core.IntegrationError):
        rejected += 1
    else:
        raise AssertionError(f"{fn} accepted {args} {kw}")


for rep in range(2):
    m = _core.Model(spec)
    bad = dict(spec)
    bad["crank_length"] = -1.0
    rejects(_core.Model, bad)
    bad = dict(spec)
    del bad["splines"]
    rejects(_core.Model, bad)
    # geometry and crank motion
    th = np.linspace(0, 7, 50)
    _core.ring_check(ring)
    _core.ring_perimeter(ring)
    _core.ring_normalize(ring, 0.5334)
    _core.ring_points(ring, th)
    _core.ring_support(ring, th[::2])
    _core.ring_radius(ring, th.astype(np.float32), mode="paper")
    _core.ring_describe(ring)
    _core.crank_info(ring, 90.0, nodes=64)
    _core.crank_time(ring, 90.0, th)
    _core.crank_motion(ring, 90.0, th / 10)
    rejects(_core.ring_radius, ring, [0.0, np.nan])
    rejects(_core.crank_time, ring, 90.0, th, nodes=2 ** 40)
    rejects(_core.ring_points, (1.0, 1.0, 3.0, 1.0, 0.0), th)
    # the model's methods
    q = np.array([0.8, -1.2, 0.1])
    for k in range(m.nact):
        m.actuator_length(k, q)
        m.muscle_force(k, 0.5, 1.0, 0.3)
        m.equilibrium(k, 0.5, 0.3)
    m.path_length(0, q)
    rejects(m.path_length, 10 ** 6, q)
    m.leg_points(q)
    for p in range(m.npath):
        m.path_points(p, q)
    rejects(m.path_points, 10 ** 6, q)
    rejects(m.leg_points, q[:2])
    y = np.concatenate([[0.3, 0.0], np.full(m.nact, 0.2), np.ones(m.nact), np.zeros(m.nact + 2)])
    m.kinematics(0.5, 9.4, 0.3, 0.0)
    m.leg_eval(0.5, 9.4, 0.0, 0.1, exc, y)
    m.rhs_time(0.5, 9.4, 0.0, 0.1, exc, y, 3)
    rejects(m.leg_eval, 0.5, 9.4, 0.0, 0.1, exc, y[:-1])
    _core.curve("tendon", np.linspace(0.9, 1.1, 20), 0.033)
    _core.passive_moments(1, np.tile(q, 4), np.zeros(12), 0.1)
    rejects(_core.passive_moments, 7, q, q, 0.1)
    # simulations: recorded, not recorded, failing, rejected; a batch on two threads
    info, rec = _core.simulate(m, ring, exc, 90.0, cycles=1, rtol=1e-4, atol=1e-4, one_leg=0,
                               samples_per_cycle=20)
    assert rec.shape[1] == 21 and np.isfinite(info["mean_power"]).all()
    _core.simulate(m, ring, exc, 90.0, cycles=1, rtol=1e-3, atol=1e-3, samples_per_cycle=0,
                   linsolver=1)
    rejects(_core.simulate, m, ring, exc, 90.0, cycles=1, max_steps=10)
    rejects(_core.simulate, m, ring, exc, 90.0, cycles=0, steady=(1, 8, 1e-4))
    rejects(_core.simulate, m, ring, np.r_[exc[:-1], np.inf], 90.0)
    rings = np.array([ring, chainopt.Chainring.circular().params, ring])
    excs = np.array([exc, exc, exc])
    p, st = _core.simulate_batch(m, rings, excs, 90.0, threads=2, cycles=1, rtol=1e-3,
                                 atol=1e-3)
    assert (st == 0).all()
    p, st = _core.simulate_batch(m, rings, excs, 90.0, threads=2, cycles=1, max_steps=10)
    assert (st != 0).all()
    rejects(_core.simulate_batch, m, rings[:2], excs, 90.0)
    del m
# the public layer once
res = chainopt.simulate(rider, chainopt.paper_optimum(90), cadence_rpm=90, cycles=1, rtol=1e-4,
                        atol=1e-4, samples_per_cycle=20)
print(f"valgrind_check: driver done ({rejected} rejected inputs, "
      f"{res.mean_crank_power:.1f} W)")
EOF

# the interpreter binary itself: a wrapper script (pyenv shim, venv launcher) would be what
# memcheck traces, and the exec into the real interpreter would leave it without a summary
PYEXE=$("$PYTHON" -c 'import sys; print(sys.executable)')
echo "valgrind_check: running $PYEXE under valgrind memcheck (a few minutes)"
status=0
PYTHONMALLOC=malloc "$VALGRIND" --tool=memcheck --leak-check=full --show-leak-kinds=definite,indirect \
    --errors-for-leak-kinds=none --error-exitcode=1 --num-callers=40 \
    --suppressions="$HERE/valgrind-python.supp" --log-file="$WORK/memcheck.log" \
    "$PYEXE" "$WORK/drive.py" || status=$?

# leak records whose allocation stack passes through chainopt code
"$PYTHON" - "$WORK/memcheck.log" <<'EOF' || status=1
import re
import sys

text = open(sys.argv[1]).read()
ours = re.compile(r"_core\.cpython|_coremodule\.c|/csrc/|\bco_[a-z_]+ \(|chainopt|CVode|SUNContext|"
                  r"N_VNew|SUNLinSol|SUNDenseMatrix")
own = {"definitely": [0, 0], "indirectly": [0, 0]}
for rec in re.split(r"\n==\d+== \n", text):
    m = re.search(r"([\d,]+) (?:\([\d,]+ direct, [\d,]+ indirect\) )?bytes in ([\d,]+) blocks "
                  r"are (definitely|indirectly) lost", rec)
    if m and ours.search(rec):
        own[m.group(3)][0] += int(m.group(1).replace(",", ""))
        own[m.group(3)][1] += int(m.group(2).replace(",", ""))
        print(rec.strip())
summary = re.search(r"ERROR SUMMARY: .*", text)
print("valgrind_check: memcheck " + (summary.group(0) if summary else "summary missing"))
for line in re.findall(r"==\d+==\s+(definitely lost|indirectly lost|possibly lost|still reachable"
                       r"|suppressed): (.*)", text):
    print(f"valgrind_check:   {line[0]}: {line[1]} (all, interpreter included)")
for kind, (nbytes, nblocks) in own.items():
    print(f"valgrind_check:   {kind} lost from chainopt code: {nbytes} bytes in {nblocks} blocks")
bad = not summary or not summary.group(0).startswith("ERROR SUMMARY: 0 errors") or any(
    v[1] for v in own.values())
sys.exit(1 if bad else 0)
EOF
if [ "$status" -ne 0 ]; then
    echo "valgrind_check: FAILED; memcheck log:" >&2
    cat "$WORK/memcheck.log" >&2
    exit 1
fi
echo "valgrind_check: OK"
