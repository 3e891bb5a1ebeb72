"""Scan seatings of the default rider for room inside the published pedaling envelope.

For every saddle distance, seat-tube angle and pedal-spindle position on a grid, compute
chainopt.joint_ranges.kinematic_bound (10-deg crank grid, 2-deg foot grid): the least knee/ankle
violation any foot motion allows and, where that is zero, the least hip range of motion of such a
cycle.  Prints how many seatings keep knee and ankle inside and the smallest hip bound among
them (docs/model.md, "Joint ranges").  About 3 min on one core.

    python tools/joint_range_scan.py [--crank-length 0.175]
"""
import argparse
import itertools
import math

import numpy as np

from chainopt import Rider, joint_ranges as J


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--crank-length", type=float, default=0.175)
    args = ap.parse_args()
    r0 = Rider.default(crank_length=args.crank_length)
    th = np.arange(0.0, 360.0, 10.0)
    rows = []
    grid = itertools.product((65.0, 72.0, 80.0), np.arange(0.70, 0.805, 0.01),
                             np.arange(0.06, 0.201, 0.02), np.arange(-0.02, -0.0905, -0.01))
    for ang, d, sx, sy in grid:
        a = math.radians(ang)
        r = r0.with_(spindle_x=float(sx), spindle_y=float(sy), hip_x=-d * math.cos(a),
                     hip_y=d * math.sin(a))
        kb = J.kinematic_bound(r, th, grid_deg=2.0)
        rows.append((ang, d, sx, sy, kb.worst_deg, kb.hip_rom_lower_deg))
    feas = [x for x in rows if x[4] == 0.0]
    print(f"{len(rows)} seatings (crank {1e3 * args.crank_length:g} mm): {len(feas)} keep knee "
          "and ankle inside the envelope")
    if feas:
        best = min(feas, key=lambda x: x[5])
        print(f"  least hip range of motion among them: {best[5]:.1f} deg (published at most "
              f"{J.envelope()['hip_rom_max']:g}) at saddle {best[1]:.2f} m, seat tube "
              f"{best[0]:g} deg, spindle ({best[2]:.2f}, {best[3]:.2f}) m in the calcaneus frame")
        pos = sorted({(round(float(x[2]), 2), round(float(x[3]), 2)) for x in feas})
        print("  their spindle positions (m): " + ", ".join(f"({a:.2f}, {b:.2f})" for a, b in pos))
    fin = [x[4] for x in rows if 0.0 < x[4] < math.inf]
    if fin:
        print(f"  least knee/ankle violation among the others: {min(fin):.2f} deg")


if __name__ == "__main__":
    main()
