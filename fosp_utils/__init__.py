"""fosp_utils: the helper package of the fractional Smith-like predictor book.

The public contract is small::

    from fosp_utils import Design, Plant, evaluate, simulate, loop_frd
    design = Design(kp, ki, lam, chi)
    ev = evaluate(design, plant=Plant(), model=None, method="exact")
    ev.itae, ev.energy, ev.stable
    simulate(design).to_time_response()    # control.TimeResponseData
    loop_frd(design)                       # control.FrequencyResponseData of L = Gc (G + G3)

The older form ``evaluate(kp, ki, lam, chi, plant=..., ...)`` gives the same
result bit for bit.

``import fosp_utils`` does not import scipy, python-control or matplotlib:
the functions that need them import them when first called. Each process of
a sweep pays for its imports, and scipy alone is about 0.4 s of start-up on a
2-core machine; a sweep worker needs none of the three.
"""

from fosp_utils.approx import ApproxSettings
from fosp_utils.batch import evaluate_batch
from fosp_utils.exact import ACCURACY_THRESHOLD, AccuracyWarning
from fosp_utils.export import export_design
from fosp_utils.floor import FloorResult, itae_floor
from fosp_utils.identify import Identification, identify
from fosp_utils.lti import TimeResult, closed_loop_frd, loop_frd
from fosp_utils.models import Design, Plant, loop_responses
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
    "ApproxSettings",
    "loop_responses",
    "loop_frd",
    "closed_loop_frd",
    "TimeResult",
]
__version__ = "0.1.0"
