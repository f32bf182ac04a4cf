"""Trajectory standardisation: every episode becomes ``length`` steps (paper §III-B, §IV-C1).

A variant names what happens to a trajectory of T steps when T < L (extension) and when T > L
(truncation); T == L is returned unchanged by every variant.

    variant                               T < L (extend)           T > L (truncate)
    end_extension_linear_truncation       end extension            linear
    interp_linear_truncation              linear                   linear
    mirror_extension_linear_truncation    mirror extension         linear
    interp_direct_truncation              linear                   direct
    interp_uniform_truncation             linear                   uniform sampling
    ceiling_pad_subsample                 pad (CEILing)            subsample (CEILing)

The first five are the paper's (Fig. 6a, AIA's); the last is what CEILing's code does to every
trajectory (``downsample_traj`` in its src/utils.py), the baselines' standardisation.

- linear (both ways): output step i sits at source time t_i = i (T-1)/(L-1), so the first and
  the last steps line up; each output step is taken from its nearest source step.
- end extension: the T steps unchanged, then L-T copies of the final step in which the robot
  holds still (zero joint deltas, the final gripper command).
- mirror extension: the trajectory is walked back and forth (0..T-1, T-2..0, 1..T-1, ...; the
  turning step is not repeated) for as many whole back-and-forth cycles as it takes to reach at
  least L steps, so the extended trajectory still ends on the terminal step; that is then
  linearly resampled down to L. A single-step trajectory has nothing to reflect and is
  end-extended.
- direct truncation: the first L-1 steps plus the terminal step, copied as they are.
- uniform sampling truncation: L source steps evenly spaced, first and last included
  (round(t_i), halves rounded up).
- CEILing's pad: the T steps, then L-T copies of the last step, every array as recorded (its
  action and its label too). CEILing's subsample: source steps round(linspace(0, T-1, L)) with
  numpy's rounding (halves to even), every array as recorded. Nothing is interpolated.

What each array becomes:
- frames, scene frames, source, feedback, stages, weights and the whole action (joint deltas and
  the gripper command) come from each output step's nearest source step, round(t_i) with halves
  rounded up: every (observation, action) pair the policy learns from is one that was recorded,
  CEILing's convention, fixed before any result. The returned ``index`` holds that source step
  for every output step.
- proprioception too: an output step's joint angles are those of the frame it shows, never a
  blend that no recorded step had (docs/teaching.md).
- ``rescale_deltas`` (the ablation ``aia-std-rescaled``, not AIA) treats joint deltas as
  displacements instead: with C(t) the commanded joint position (the running sum of deltas,
  C(k) = a_0 + ... + a_{k-1}, linear between steps), the joint delta of output step i < L-1 is
  C(t_{i+1}) - C(t_i), about (T-1)/(L-1) times the local delta, the last output step keeps
  the terminal delta a_{T-1}, and proprioception is interpolated linearly at t_i. Then the linear, mirror, uniform and end-extension outputs sum to
  the input's total displacement (a reflected stretch moves back, so its deltas are negated);
  direct truncation still copies its deltas as recorded.

Terminal states are preserved: the last output step shows the last input step (state, labels;
its action too, except end extension, whose appended hold steps have zero joint deltas).
Per-step delay compensation and weighting run before this, in control steps of the recording.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

VARIANTS = (  # the paper's five (Fig. 6a)
    "end_extension_linear_truncation",
    "interp_linear_truncation",
    "mirror_extension_linear_truncation",
    "interp_direct_truncation",
    "interp_uniform_truncation",
)
CEILING_VARIANT = "ceiling_pad_subsample"  # CEILing's downsample_traj: the baselines'
ALL_VARIANTS = (*VARIANTS, CEILING_VARIANT)
DEFAULT_LENGTH = 150
JOINTS = 7  # action = 7 joint deltas + gripper command
NEAREST_FIELDS = ("frames", "scene_frames", "source", "feedback", "stages", "weights")


class Standardised(NamedTuple):
    arrays: dict[str, np.ndarray]  # the per-step arrays given, each with ``length`` steps
    index: np.ndarray  # (length,) int64: the source step each output step was taken from


def standardise(
    episode: Mapping[str, Any] | Any,
    length: int = DEFAULT_LENGTH,
    variant: str = "interp_linear_truncation",
    rescale_deltas: bool = False,
) -> Standardised:
    """Resample an episode's per-step arrays to exactly ``length`` steps.

    ``episode`` is a mapping or an object (such as ``Episode``) with ``proprio`` (T, 8) and
    ``actions`` (T, 8), and optionally any of frames, scene_frames, source, feedback, stages,
    weights; the arrays given come back, resampled, with their dtypes. Joint deltas come from
    the nearest source step as recorded unless ``rescale_deltas`` (an ablation) asks for them
    to be rescaled to keep the total displacement.
    """
    if variant not in ALL_VARIANTS:
        raise ValueError(
            f"unknown standardisation variant {variant!r}; one of: {', '.join(ALL_VARIANTS)}"
        )
    if rescale_deltas and variant == CEILING_VARIANT:
        raise ValueError(f"{CEILING_VARIANT} takes every array as recorded: it cannot rescale deltas")
    if length < 2:
        raise ValueError(f"standard length must be at least 2, got {length}")
    arrays = _per_step_arrays(episode)
    arrays["index"] = np.arange(len(arrays["actions"]), dtype=np.int64)
    steps = len(arrays["actions"])
    resample = _rescaled if rescale_deltas else _nearest
    if steps == length:
        out = {name: value.copy() for name, value in arrays.items()}
    elif variant == CEILING_VARIANT:
        out = _take(arrays, ceiling_steps(steps, length))
    elif steps > length:
        if variant == "interp_direct_truncation":
            out = _take(arrays, np.r_[0 : length - 1, steps - 1])
        elif variant == "interp_uniform_truncation":
            picked = _nearest_steps(steps, length)
            out = resample(arrays, picked.astype(np.float64), picked)
        else:
            out = _linear(arrays, length, resample)
    elif variant == "end_extension_linear_truncation" or (
        variant == "mirror_extension_linear_truncation" and steps == 1
    ):
        out = _end_extend(arrays, length)
    elif variant == "mirror_extension_linear_truncation":
        walk = _mirror_walk(steps, length)
        out = _linear(resample(arrays, walk.astype(np.float64), walk), length, resample)
    else:
        out = _linear(arrays, length, resample)
    index = out.pop("index")
    return Standardised(out, index)


def ceiling_steps(steps: int, length: int) -> np.ndarray:
    """The source step of each output step in CEILing's ``downsample_traj``: the last step
    repeated to pad a short trajectory, ``round(linspace(0, steps-1, length))`` (numpy's
    rounding, halves to even) to subsample a long one."""
    if steps <= length:
        return np.r_[0:steps, np.full(length - steps, steps - 1)].astype(np.int64)
    return np.round(np.linspace(start=0, stop=steps - 1, num=length)).astype(np.int64)


def _per_step_arrays(episode: Mapping[str, Any] | Any) -> dict[str, np.ndarray]:
    def field(name: str) -> Any:
        return episode.get(name) if isinstance(episode, Mapping) else getattr(episode, name, None)

    arrays = {
        name: np.asarray(value)
        for name in ("proprio", "actions", *NEAREST_FIELDS)
        if (value := field(name)) is not None
    }
    for required in ("proprio", "actions"):
        if required not in arrays:
            raise ValueError(f"episode has no {required!r} array")
    steps = len(arrays["actions"])
    if steps == 0:
        raise ValueError("cannot standardise an empty episode")
    if arrays["actions"].ndim != 2 or arrays["actions"].shape[1] != JOINTS + 1:
        raise ValueError(
            f"actions has shape {arrays['actions'].shape}, expected ({steps}, {JOINTS + 1})"
        )
    for name, value in arrays.items():
        if len(value) != steps:
            raise ValueError(f"{name} has {len(value)} steps, actions has {steps}")
    return arrays


def _nearest_steps(steps: int, length: int) -> np.ndarray:
    """round(i (steps-1)/(length-1)), halves up, in integers so that ties are exact."""
    i = np.arange(length, dtype=np.int64)
    return (2 * i * (steps - 1) + (length - 1)) // (2 * (length - 1))


def _linear(arrays: dict[str, np.ndarray], length: int, resample) -> dict[str, np.ndarray]:
    steps = len(arrays["actions"])
    times = np.arange(length, dtype=np.float64) * (steps - 1) / (length - 1)
    return resample(arrays, times, _nearest_steps(steps, length))


def _nearest(
    arrays: dict[str, np.ndarray], times: np.ndarray, nearest: np.ndarray
) -> dict[str, np.ndarray]:
    """Sample at source ``times``: every array, proprioception and actions included, from the
    ``nearest`` source step as recorded, so each output step is a step that was recorded."""
    return _take(arrays, nearest)


def _rescaled(
    arrays: dict[str, np.ndarray], times: np.ndarray, nearest: np.ndarray
) -> dict[str, np.ndarray]:
    """As ``_nearest``, but joint deltas become displacements between consecutive ``times``
    (the last one must be the terminal step, steps-1, which keeps its own delta), and
    proprioception is interpolated at ``times``, as the studio standardised before."""
    out = _nearest(arrays, times, nearest)
    proprio = arrays["proprio"]
    out["proprio"] = _lerp(proprio.astype(np.float64), times).astype(proprio.dtype)
    actions = arrays["actions"]
    joint_deltas = actions[:, :JOINTS].astype(np.float64)
    commanded = np.concatenate([np.zeros((1, JOINTS)), np.cumsum(joint_deltas[:-1], axis=0)])
    resampled = np.empty((len(times), JOINTS + 1))
    resampled[:-1, :JOINTS] = np.diff(_lerp(commanded, times), axis=0)
    resampled[-1, :JOINTS] = joint_deltas[-1]
    resampled[:, JOINTS] = actions[nearest, JOINTS]
    out["actions"] = resampled.astype(actions.dtype)
    return out


def _lerp(values: np.ndarray, times: np.ndarray) -> np.ndarray:
    last = len(values) - 1
    lower = np.clip(np.floor(times).astype(np.int64), 0, last)
    upper = np.minimum(lower + 1, last)
    fraction = (times - lower)[:, None]
    return values[lower] + fraction * (values[upper] - values[lower])


def _take(arrays: dict[str, np.ndarray], steps: np.ndarray) -> dict[str, np.ndarray]:
    return {name: value[steps] for name, value in arrays.items()}


def _end_extend(arrays: dict[str, np.ndarray], length: int) -> dict[str, np.ndarray]:
    steps = len(arrays["actions"])
    out = _take(arrays, np.r_[0:steps, np.full(length - steps, steps - 1)])
    out["actions"][steps:, :JOINTS] = 0
    return out


def _mirror_walk(steps: int, length: int) -> np.ndarray:
    """Source steps of the back-and-forth walk: whole cycles until at least ``length`` steps."""
    cycle = 2 * (steps - 1)
    cycles = -(-(length - steps) // cycle)
    back_and_forth = np.r_[steps - 2 : -1 : -1, 1:steps]
    return np.concatenate([np.arange(steps), np.tile(back_and_forth, cycles)])
