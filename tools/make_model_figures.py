"""Write the model figures to docs/figures/: moment arms of every actuator over the reachable
range, passive joint moments, one simulated cycle at 90 rpm, and the joint ranges against the
published pedaling envelope.

    python tools/make_model_figures.py [OUT_DIR]
"""
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import chainopt  # noqa: E402
from chainopt.plotting import (plot_cycle, plot_joint_ranges, plot_moment_arms,  # noqa: E402
                               plot_passive_moments)

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(out=None):
    out = out or os.path.join(REPO, "docs", "figures")
    os.makedirs(out, exist_ok=True)
    rider = chainopt.Rider.default()
    res = chainopt.simulate(rider, chainopt.Chainring.circular(), cadence_rpm=90)
    axes = plot_moment_arms(rider, res)
    axes[0][0].figure.suptitle("Moment arms of the 15 actuators (right leg, default rider)")
    axes[0][0].figure.tight_layout()
    axes[0][0].figure.savefig(os.path.join(out, "moment_arms.png"), dpi=110)
    axes = plot_passive_moments(rider, res)
    axes[0].figure.tight_layout()
    axes[0].figure.savefig(os.path.join(out, "passive_moments.png"), dpi=110)
    axes = plot_cycle(res)
    axes[0].figure.tight_layout()
    axes[0].figure.savefig(os.path.join(out, "simulated_cycle_90rpm.png"), dpi=110)
    axes = plot_joint_ranges(rider, res)
    axes[0].figure.tight_layout()
    axes[0].figure.savefig(os.path.join(out, "joint_ranges_90rpm.png"), dpi=110)
    plt.close("all")
    print(f"mean crank power {res.mean_crank_power:.1f} W; figures in {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])
