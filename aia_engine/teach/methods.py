"""Methods as configurations: a method is a protocol, a labelling and a weighting, not a code path.

Adding a method is adding an entry to ``METHODS``. Each sets:

- ``protocol``: ``none`` (demonstrations only), ``reactive`` corrections, ``proactive`` full
  demonstrations, or ``evaluative`` good/bad labels only;
- which steps train: agent steps the teacher left unmarked (``use_agent_steps``), whether a bad
  mark zeroes a step (``use_bad_labels``), teacher corrections (``use_corrections``);
- ``alpha``: the correction weight: ``constant`` (``alpha_value``), ``ceil`` (paper Eq. 1, its
  counts as CEILing's code makes them: demonstration steps included) or
  ``correction_frequency`` (paper Eq. 2, AIA: autonomous steps only);
- ``delay_truncation``: steps dropped at the start of each correction segment;
- ``standardise``: a trajectory standardisation variant (or none) and its ``length``, or, with
  ``length_from_demos``, the median length of the session's initial demonstrations; it applies
  to all of a method's data, the pre-training demonstrations included. Joint deltas are taken
  as recorded from the nearest source step; ``rescale_deltas`` rescales them instead;
- ``sirius``: down-weight the agent steps just before each take-over.

The baselines (BC, EVA, IWR, HG-DAgger, CEIL) run as CEILing's code runs them: every trajectory
padded or subsampled to 150 steps (``ceiling_pad_subsample``), HG-DAgger and IWR as its
``dagger`` and ``iwr`` feedback types (corrections weighted by Eq. 1's alpha; HG-DAgger's other
agent steps weigh 0, IWR's 1).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

from aia_engine.aia.standardise import CEILING_VARIANT, VARIANTS
from aia_engine.errors import AiaError


@dataclass(frozen=True)
class Method:
    name: str
    description: str
    protocol: str = "reactive"
    use_agent_steps: bool = True
    use_bad_labels: bool = True
    use_corrections: bool = True
    alpha: str = "constant"
    alpha_value: float = 1.0
    delay_truncation: int = 0
    standardise: str | None = None
    length: int = 150
    length_from_demos: bool = False
    rescale_deltas: bool = False
    sirius: bool = False

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def pretraining(self) -> dict:
        """What the round-0 policy depends on besides the session's round-0 settings: how the
        demonstrations are standardised."""
        return {k: getattr(self, k) for k in ROUND0_METHOD_FIELDS}

    def standardisation_label(self) -> str:
        """e.g. ``interp-linear 150``, ``ceiling 150``, ``interp-linear 150 rescaled``, or ``-``."""
        if self.standardise is None:
            return "-"
        length = "demos" if self.length_from_demos else str(self.length)
        return " ".join([short_variant(self.standardise), length] + ["rescaled"] * self.rescale_deltas)


STANDARD_VARIANT = "interp_linear_truncation"
ROUND0_METHOD_FIELDS = ("standardise", "length", "length_from_demos", "rescale_deltas")

_BASE = {
    "bc": Method(
        "bc", "behavioural cloning on the initial demonstrations only (padded/subsampled to 150 "
        "steps as CEILing's)", protocol="none", standardise=CEILING_VARIANT,
    ),
    "eva": Method(
        "eva", "evaluative feedback only: the teacher marks bad steps, never takes over (CEILing's "
        "evaluative)", protocol="evaluative", use_corrections=False, standardise=CEILING_VARIANT,
    ),
    "hg_dagger": Method(
        "hg_dagger", "HG-DAgger as CEILing's dagger: corrections alpha by Eq. 1, other agent steps 0, "
        "demonstrations 1", use_agent_steps=False, alpha="ceil", standardise=CEILING_VARIANT,
    ),
    "iwr": Method(
        "iwr", "intervention-weighted regression as CEILing's iwr: corrections alpha by Eq. 1, every "
        "other step 1", use_bad_labels=False, alpha="ceil", standardise=CEILING_VARIANT,
    ),
    "ceil": Method(
        "ceil", "CEILing: good 1, bad 0, corrections alpha by CEIL's rule (Eq. 1)", alpha="ceil",
        standardise=CEILING_VARIANT,
    ),
    "aia": Method(
        "aia", "AIA: CEIL plus delay compensation (10 steps), correction-frequency alpha (Eq. 2) "
        "and trajectory standardisation of all its data to 150 steps (linear interpolation, actions as "
        "recorded)",
        alpha="correction_frequency", delay_truncation=10, standardise=STANDARD_VARIANT,
    ),
}


def _ablations() -> dict[str, Method]:
    """The paper's Fig. 6 variations of AIA, one setting changed at a time."""
    aia = _BASE["aia"]
    out = {}
    for variant in VARIANTS:  # Fig. 6a
        name = f"aia-std-{short_variant(variant)}"
        out[name] = replace(aia, name=name, description=f"AIA with standardisation {variant}", standardise=variant)
    out["aia-std-rescaled"] = replace(
        aia, name="aia-std-rescaled", rescale_deltas=True,
        description="AIA with joint deltas rescaled under resampling to keep each trajectory's "
        "displacement (not taken as recorded)",
    )
    for k in (0, 3, 5, 7, 10, 12, 15):  # Fig. 6b
        out[f"aia-trunc-{k}"] = replace(
            aia, name=f"aia-trunc-{k}", description=f"AIA dropping {k} steps per correction segment", delay_truncation=k
        )
    for label, alpha in (("constant", "constant"), ("ceil", "ceil"), ("frequency", "correction_frequency")):  # Fig. 6c
        out[f"aia-alpha-{label}"] = replace(
            aia, name=f"aia-alpha-{label}", description=f"AIA with alpha rule {alpha}", alpha=alpha
        )
    for protocol in ("proactive", "reactive"):  # Fig. 6d
        out[f"aia-{protocol}"] = replace(
            aia, name=f"aia-{protocol}", description=f"AIA with {protocol} guidance", protocol=protocol
        )
    out["aia-len-demos"] = replace(
        aia, name="aia-len-demos", length_from_demos=True,
        description="AIA standardising to the median length of the initial demonstrations, not 150 steps",
    )
    out["aia-sirius"] = replace(
        aia, name="aia-sirius", description="AIA plus Sirius-style down-weighting before take-overs", sirius=True
    )
    return out


def short_variant(variant: str) -> str:
    """end_extension_linear_truncation -> end-linear: the extension and the truncation;
    CEILing's pad and subsample -> ceiling."""
    if variant == CEILING_VARIANT:
        return "ceiling"
    return variant.replace("_extension", "").replace("_truncation", "").replace("_", "-")


def methods() -> dict[str, Method]:
    return {**_BASE, **_ablations()}


def round0_method(name: str) -> str:
    """The first method whose round 0 is the same as ``name``'s (the same standardisation of
    the demonstrations): sessions of the two may share one pre-training. The baselines share
    BC's; AIA and the ablations that keep its standardisation share AIA's."""
    own = method(name).pretraining
    return next(m.name for m in methods().values() if m.pretraining == own)


class UnknownMethodError(AiaError):
    def __init__(self, name: str) -> None:
        super().__init__(f"unknown method {name!r}; valid methods: {', '.join(methods())}")
        self.name = name


def method(name: str) -> Method:
    try:
        return methods()[name]
    except KeyError:
        raise UnknownMethodError(name) from None
