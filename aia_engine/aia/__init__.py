"""AIA's mechanisms as pure functions over episode arrays (no simulator, no torch).

Order for one recorded episode, all in control steps as recorded except the last:
    weights = step_weights(feedback, alpha)           # alpha from the session's cumulative counts
    weights = compensate_delay(weights, feedback, k)  # drop the reaction at each correction start
    weights = sirius_downweight(weights, source)      # optional (Sirius baseline), off by default
    arrays, index = standardise({...episode arrays, "weights": weights}, 150, variant)

Joint deltas are taken as recorded from each output step's nearest source step (CEILing's
convention); ``rescale_deltas`` is the ablation that rescales them.
"""

from aia_engine.aia.delay import DEFAULT_DELAY_STEPS, compensate_delay, correction_segments
from aia_engine.aia.standardise import (
    ALL_VARIANTS,
    CEILING_VARIANT,
    DEFAULT_LENGTH,
    VARIANTS,
    Standardised,
    ceiling_steps,
    standardise,
)
from aia_engine.aia.weighting import (
    alpha_ceil,
    alpha_constant,
    alpha_correction_frequency,
    correction_frequency,
    feedback_counts,
    sirius_downweight,
    step_weights,
)

__all__ = [
    "ALL_VARIANTS",
    "CEILING_VARIANT",
    "DEFAULT_DELAY_STEPS",
    "DEFAULT_LENGTH",
    "VARIANTS",
    "Standardised",
    "alpha_ceil",
    "alpha_constant",
    "alpha_correction_frequency",
    "ceiling_steps",
    "compensate_delay",
    "correction_frequency",
    "correction_segments",
    "feedback_counts",
    "sirius_downweight",
    "standardise",
    "step_weights",
]
