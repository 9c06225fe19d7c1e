"""robomimic HDF5 writer: one ``OUT/dataset.hdf5`` in robomimic's documented dataset structure.

Structure (robomimic docs, "Datasets > Overview > Dataset Structure", robomimic 0.5)::

    data                      attrs total (frames), env_args (JSON: env_name, type, env_kwargs)
      demo_<i>                attrs num_samples (+ our provenance)
        actions   (N, 9)      the action feature (master response or slave command)
        rewards   (N,)        0, and 1 at the last frame of a successful trial (sparse)
        dones     (N,)        1 at the last frame
        obs/<key>, next_obs/<key>   state (N, 9) and every extra feature (N, k)
    mask/<filter key>         demo names: success, failure, and one key per condition

``next_obs`` is ``obs`` one frame on (the last frame repeated), because robomimic loads it by
default (``train.hdf5_load_next_obs``). Values stay in physical units (float64); robomimic's
docs ask for actions in [-1, 1], which its ``train.action_config`` normalisation ("min_max")
provides. There is no robomimic environment class for this robot: ``env_args.type`` is null,
so train with rollouts disabled.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from .episodes import ExportPlan, Frames, iterate_frames
from .features import STATE_KEY, Feature
from .hdf5_common import episode_attrs, features_json, set_attrs, simulated

FILE_NAME = "dataset.hdf5"
STATE_OBS_KEY = "state"


def obs_key(feature: Feature) -> str:
    """robomimic observation key of a feature: ``state`` for the slave's, else its key."""
    return STATE_OBS_KEY if feature.key == STATE_KEY else feature.key


def write_robomimic(plan: ExportPlan, out: Path) -> dict[str, Any]:
    """Writes ``out/dataset.hdf5``; returns what the manifest should say of the format."""
    obs_features = (plan.features.state, *plan.features.extras)
    total = 0
    lengths: list[int] = []
    sims: list[bool] = []
    with h5py.File(out / FILE_NAME, "w") as f:
        data = f.create_group("data")
        for episode, frames in iterate_frames(plan):
            demo = data.create_group(f"demo_{episode.index}")
            _write_demo(demo, plan, frames, obs_features, episode.trial.success)
            set_attrs(demo, {"num_samples": len(frames), **episode_attrs(episode, len(frames))})
            total += len(frames)
            lengths.append(len(frames))
            sims.append(simulated(plan, frames))
        data.attrs["total"] = total
        data.attrs["env_args"] = json.dumps(_env_args(plan, all(sims)))
        data.attrs["bilateral_features"] = features_json(plan, {STATE_KEY: STATE_OBS_KEY})
        data.attrs["bilateral_schema"] = json.dumps(plan.schema.raw, ensure_ascii=False)
        data.attrs["fps"] = plan.rate_hz
        _write_masks(f, plan)
    return {"format": "robomimic", "file": FILE_NAME, "frames": lengths}


def _write_demo(
    demo: h5py.Group,
    plan: ExportPlan,
    frames: Frames,
    obs_features: Iterable[Feature],
    success: bool,
) -> None:
    """actions, rewards, dones, obs and next_obs of one trial."""
    n = len(frames)
    demo.create_dataset("actions", data=plan.features.action.values(frames.rows))
    rewards = np.zeros(n, dtype=np.float64)
    dones = np.zeros(n, dtype=np.int64)
    dones[-1] = 1
    rewards[-1] = 1.0 if success else 0.0
    demo.create_dataset("rewards", data=rewards)
    demo.create_dataset("dones", data=dones)
    obs = demo.create_group("obs")
    next_obs = demo.create_group("next_obs")
    for feature in obs_features:
        values = feature.values(frames.rows).reshape(n, -1)
        key = obs_key(feature)
        obs.create_dataset(key, data=values)
        next_obs.create_dataset(key, data=np.concatenate([values[1:], values[-1:]], axis=0))


def _env_args(plan: ExportPlan, simulated_all: bool) -> dict[str, Any]:
    """robomimic's env metadata: a name, no environment type, and how the data was made."""
    tasks = sorted({s.task for s in plan.sets})
    return {
        "env_name": "bilateral_" + "+".join(tasks),
        "type": None,
        "env_kwargs": {
            "tasks": tasks,
            "rate_hz": plan.rate_hz,
            "control_rate_hz": plan.schema.control_rate_hz,
            "simulated": simulated_all,
            "autonomous": plan.autonomous,
            "action_role": plan.features.action.role,
            "schema": plan.schema.version,
        },
    }


def _write_masks(f: h5py.File, plan: ExportPlan) -> None:
    """Filter keys (``mask/<key>``: demo names as bytes) for success and each condition."""
    groups: dict[str, list[str]] = {}
    for e in plan.episodes:
        name = f"demo_{e.index}"
        groups.setdefault("success" if e.trial.success else "failure", []).append(name)
        if e.trial.condition:
            groups.setdefault(e.trial.condition, []).append(name)
        if len(plan.sets) > 1:
            groups.setdefault(e.trial_set.task, []).append(name)
    mask = f.create_group("mask")
    for key, demos in groups.items():
        mask.create_dataset(key.replace("/", "_"), data=np.array(demos, dtype="S"))
