"""`aia export SESSION --format robomimic FILE.hdf5`: the session's episodes in robomimic's
HDF5 dataset layout (written with h5py, the optional extra ``robomimic``).

    data                       attrs: total (steps), env_args (JSON: env_name, env_type,
                               env_kwargs), aia (JSON: the session, the label codes)
      demo_N                   attrs: num_samples, kind, round, episode, file, seed, success,
                               interventions, scene_recorded
        obs/robot0_eye_in_hand_image   (T, 128, 128, 3) uint8  wrist camera, before the action
        obs/agentview_image            (T, H, W, 3) uint8      scene camera (black where the
                                                               episode did not record it)
        obs/robot0_joint_pos           (T, 7) float32          joint angles, rad
        obs/robot0_gripper_opening     (T, 1) float32          gripper opening, m
        actions                        (T, 8) float32          7 joint deltas (rad, within
                                                               ±0.1) + gripper command (±1)
        rewards                        (T,) float32            1 on the last step of a success
        dones                          (T,) uint8              1 on the last step
        source                         (T,) uint8              who acted: 0 demo, 1 agent, 2 teacher
        feedback                       (T,) uint8              0 good, 1 bad, 2 correction, 3 idle
    mask/<filter>              demo names (bytes): demonstrations, teaching, round_R,
                               successful, scene_camera; only filters that name a demo

Demos are numbered in training order: the demonstrations, then each round's episodes. Actions
already lie in [-1, 1], as robomimic expects, and are written as recorded. ``source`` and
``feedback`` sit beside ``actions`` so a config can load them as dataset keys
(``train.dataset_keys``) to weight or filter steps. There is no ``next_obs``: robomimic's BC
does not load it (``train.hdf5_load_next_obs = False``).
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from aia_engine import __version__
from aia_engine.data.dataset_export import (
    atomic_file,
    load_session_episode,
    output_file,
    require_writer,
    rewards_and_dones,
    scene_or_black,
    scene_shape,
    session_episodes,
)
from aia_engine.data.labels import Feedback, Source
from aia_engine.data.session import Session
from aia_engine.text import visible

CONTROL_HZ = 20  # aia_engine.sim.world.CONTROL_HZ (that module imports pybullet)
GYM_ENV_TYPE = 2  # robomimic's EnvType.GYM_TYPE: the generic kind; no robomimic env runs these tasks
WRIST_KEY, SCENE_KEY = "robot0_eye_in_hand_image", "agentview_image"
JOINTS_KEY, GRIPPER_KEY = "robot0_joint_pos", "robot0_gripper_opening"


def export_robomimic(session_path: Path, out: Path | None, force: bool) -> str:
    h5py = require_writer("robomimic")
    session = Session.open(session_path)
    episodes = session_episodes(session)
    scene = scene_shape(session, episodes)
    target = output_file(session, out, "robomimic.hdf5", force)
    masks: dict[str, list[str]] = defaultdict(list)
    total = 0
    with atomic_file(target) as tmp, h5py.File(tmp, "w") as f:
        data = f.create_group("data")
        for n, item in enumerate(episodes):
            episode = load_session_episode(session, item)
            name = f"demo_{n}"
            demo = data.create_group(name)
            demo.attrs.update(
                {
                    "num_samples": episode.length,
                    "kind": item.kind,
                    "round": item.round,
                    "episode": item.index,
                    "file": item.file,
                    "seed": episode.seed,
                    "success": item.success,
                    "interventions": item.interventions,
                    "scene_recorded": episode.scene_frames is not None,
                }
            )
            obs = demo.create_group("obs")
            _images(obs, WRIST_KEY, episode.frames)
            if scene is not None:
                _images(obs, SCENE_KEY, scene_or_black(episode, scene))
            obs.create_dataset(JOINTS_KEY, data=episode.proprio[:, :7])
            obs.create_dataset(GRIPPER_KEY, data=episode.proprio[:, 7:])
            rewards, dones = rewards_and_dones(episode)
            demo.create_dataset("actions", data=episode.actions)
            demo.create_dataset("rewards", data=rewards)
            demo.create_dataset("dones", data=dones.astype(np.uint8))
            demo.create_dataset("source", data=episode.source)
            demo.create_dataset("feedback", data=episode.feedback)
            for mask in _masks(item, episode.scene_frames is not None):
                masks[mask].append(name)
            total += episode.length
        data.attrs["total"] = total
        data.attrs["env_args"] = json.dumps(_env_args(session, scene))
        data.attrs["aia"] = json.dumps(_description(session))
        for mask, names in masks.items():
            f.create_dataset(f"mask/{mask}", data=np.array(names, dtype="S"))
    cameras = "wrist and scene cameras" if scene else "wrist camera"
    return visible(
        f"wrote {target} (robomimic: {len(episodes)} demos, {total} steps, {cameras}; "
        f"filters: {', '.join(masks)})"
    )


def _images(group, key: str, frames: np.ndarray) -> None:
    group.create_dataset(
        key, data=frames, chunks=(1, *frames.shape[1:]) if len(frames) else None,
        compression="gzip" if len(frames) else None,
    )


def _masks(item, scene_recorded: bool) -> list[str]:
    masks = ["demonstrations"] if item.kind == "demonstration" else ["teaching", f"round_{item.round}"]
    if item.success:
        masks.append("successful")
    if scene_recorded:
        masks.append("scene_camera")
    return masks


def _env_args(session: Session, scene: tuple[int, int, int] | None) -> dict:
    spec = session.spec
    return {
        "env_name": spec.task,
        "env_type": GYM_ENV_TYPE,
        "env_kwargs": {
            "task": spec.task,
            "control_hz": CONTROL_HZ,
            "wrist_camera": [128, 128],
            "scene_camera": list(scene[:2]) if scene else None,
        },
    }


def _description(session: Session) -> dict:
    d = session.description
    return {
        "exported_by": f"aia {__version__}",
        "session": session.spec.as_dict(),
        "method": d.get("method"),
        "teacher": d.get("teacher"),
        "versions": d.get("versions"),
        "source_codes": {s.name.lower(): int(s) for s in Source},
        "feedback_codes": {f.name.lower(): int(f) for f in Feedback},
        "control_hz": CONTROL_HZ,
    }
