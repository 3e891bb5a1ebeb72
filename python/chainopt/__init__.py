"""chainopt: muscle-driven maximal-power pedaling and non-circular chainring optimization.

Scientific specification: Rankin JW, Neptune RR (2008) A theoretical analysis of an optimal
chainring shape to maximize crank power during isokinetic pedaling. J Biomech 41:1494-1502.

Public API (SI units; angles in radians unless a name ends in ``_deg``):

- :class:`Chainring` -- ring geometry (eq. 2) and the crank motion it prescribes (eq. 3);
- :class:`Rider` -- the musculoskeletal rider (gait2392 geometry, 15 actuators per leg);
- :class:`Excitation` -- muscle excitation patterns (eq. 1);
- :func:`simulate` -> :class:`SimResult` -- forward-dynamic pedaling simulation;
- :func:`paper_optimum` -- the paper's optimal rings at 60/90/120 rpm;
- :mod:`chainopt.rings` -- a library of commercial and published rings (``rings.get(key)``);
- :mod:`chainopt.export` -- manufacturable SVG / DXF drawings of a ring;
- :mod:`chainopt.joint_ranges` -- joint angles against published pedaling ranges;
- :mod:`chainopt.plotting` -- figures; :meth:`SimResult.animate` -- the rider in motion;
- :func:`explore` -- a live ring explorer in Jupyter (``pip install chainopt[jupyter]``);
- :mod:`chainopt.parallel` -- parameter studies on any executor (process pool, threads, Dask).
"""

from . import _core
from .chainring import (CHAIN_PITCH, REFERENCE_TEETH, Chainring, CrankKinematics, concavity,
                        paper_optimum)
from .excitation import GROUPS, Excitation
from .rider import ACTUATORS, Rider
from .errors import (AccuracyError, ChainoptError, ChainoptWarning, CheckpointError,
                     IntegrationError, ModelError, OptimizationError)
from .simulate import (ATOL_MAX, ENERGY_RESIDUAL_MAX, RTOL_MAX, EnergyAccount, SimResult,
                       simulate)
from .design import DesignSpace
from .optimize import OptResult, gradient, optimize
from . import study
from . import report  # registers the study's report writers
from . import parallel
from . import export, joint_ranges, rings
from .explorer import explore

__version__ = "0.1.0"

__all__ = [
    "ACTUATORS",
    "ATOL_MAX",
    "ENERGY_RESIDUAL_MAX",
    "RTOL_MAX",
    "GROUPS",
    "AccuracyError",
    "ChainoptError",
    "ModelError",
    "OptimizationError",
    "CheckpointError",
    "ChainoptWarning",
    "EnergyAccount",
    "Excitation",
    "IntegrationError",
    "Rider",
    "SimResult",
    "simulate",
    "DesignSpace",
    "OptResult",
    "gradient",
    "optimize",
    "CHAIN_PITCH",
    "REFERENCE_TEETH",
    "Chainring",
    "CrankKinematics",
    "concavity",
    "paper_optimum",
    "explore",
    "export",
    "joint_ranges",
    "rings",
    "sundials_version",
]


def sundials_version() -> str:
    """Version of the SUNDIALS library the C core was built against."""
    return _core.sundials_version()
