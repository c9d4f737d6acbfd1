"""fosp_utils: the helper package of the fractional Smith-like predictor book.

The public contract is small::

    from fosp_utils import Plant, evaluate, simulate
    ev = evaluate(kp, ki, lam, chi, plant=Plant(), model=None, method="exact")
    ev.itae, ev.energy, ev.stable
"""

from fosp_utils.batch import evaluate_batch
from fosp_utils.exact import ACCURACY_THRESHOLD, AccuracyWarning
from fosp_utils.export import export_design
from fosp_utils.floor import FloorResult, itae_floor
from fosp_utils.identify import Identification, identify
from fosp_utils.models import Design, Plant
from fosp_utils.scenario import PAPER_SCENARIO, Scenario
from fosp_utils.simulate import Evaluation, ExactSettings, Response, evaluate, simulate
from fosp_utils.stability import StabilityResult, check_stability

__all__ = [
    "Plant",
    "Design",
    "Scenario",
    "PAPER_SCENARIO",
    "ExactSettings",
    "Response",
    "Evaluation",
    "evaluate",
    "evaluate_batch",
    "AccuracyWarning",
    "ACCURACY_THRESHOLD",
    "simulate",
    "check_stability",
    "StabilityResult",
    "identify",
    "Identification",
    "export_design",
    "itae_floor",
    "FloorResult",
]
__version__ = "0.1.0"
