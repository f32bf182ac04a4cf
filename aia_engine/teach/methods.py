"""Methods as configurations: a method is a protocol, a labelling and a weighting, not a code path.

Adding a method is adding an entry to ``METHODS``. Each sets:

- ``protocol``: ``none`` (demonstrations only), ``reactive`` corrections, ``proactive`` full
  demonstrations, or ``evaluative`` good/bad labels only;
- which steps train: agent steps the teacher left unmarked (``use_agent_steps``), whether a bad
  mark zeroes a step (``use_bad_labels``), teacher corrections (``use_corrections``);
- ``alpha``: the correction weight: ``constant`` (``alpha_value``), ``ceil`` (paper Eq. 1),
  ``correction_frequency`` (paper Eq. 2, AIA) or ``iwr`` (corrections weighted so that all
  corrections together weigh as much as all other training steps, as intervention-weighted
  regression balances them);
- ``delay_truncation``: steps dropped at the start of each correction segment;
- ``standardise``: a trajectory standardisation variant (or none) and its ``length``, or, with
  ``length_from_demos``, the median length of the session's initial demonstrations (a fixed 150
  steps stretches 25-step episodes six-fold, and the policy learns to move six times slower);
- ``sirius``: down-weight the agent steps just before each take-over.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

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
    sirius: bool = False

    def as_dict(self) -> dict:
        return asdict(self)


STANDARD_VARIANT = "interp_linear_truncation"

_BASE = {
    "bc": Method("bc", "behavioural cloning on the initial demonstrations only", protocol="none"),
    "eva": Method(
        "eva", "evaluative feedback only: the teacher marks bad steps, never takes over",
        protocol="evaluative", use_corrections=False,
    ),
    "hg_dagger": Method(
        "hg_dagger", "HG-DAgger: train on the teacher's corrections only (and the demonstrations)",
        use_agent_steps=False,
    ),
    "iwr": Method(
        "iwr", "intervention-weighted regression: all steps, corrections balanced against the rest",
        use_bad_labels=False, alpha="iwr",
    ),
    "ceil": Method("ceil", "CEILing: good 1, bad 0, corrections alpha by CEIL's rule (Eq. 1)", alpha="ceil"),
    "aia": Method(
        "aia", "AIA: CEIL plus delay compensation (10 steps), correction-frequency alpha (Eq. 2) "
        "and trajectory standardisation to 150 steps",
        alpha="correction_frequency", delay_truncation=10, standardise=STANDARD_VARIANT,
    ),
}


def _ablations() -> dict[str, Method]:
    """The paper's Fig. 6 variations of AIA, one setting changed at a time."""
    from aia_engine.aia.standardise import VARIANTS

    aia = _BASE["aia"]
    out = {}
    for variant in VARIANTS:  # Fig. 6a
        name = f"aia-std-{short_variant(variant)}"
        out[name] = replace(aia, name=name, description=f"AIA with standardisation {variant}", standardise=variant)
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
    """end_extension_linear_truncation -> end-linear: the extension and the truncation."""
    return variant.replace("_extension", "").replace("_truncation", "").replace("_", "-")


def methods() -> dict[str, Method]:
    return {**_BASE, **_ablations()}


class UnknownMethodError(AiaError):
    def __init__(self, name: str) -> None:
        super().__init__(f"unknown method {name!r}; valid methods: {', '.join(methods())}")
        self.name = name


def method(name: str) -> Method:
    try:
        return methods()[name]
    except KeyError:
        raise UnknownMethodError(name) from None
