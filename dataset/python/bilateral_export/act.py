"""ACT HDF5 writer: one ``OUT/episode_<i>.hdf5`` per trial, in ACT's layout.

Layout of tonyzhaozh/act ``record_sim_episodes.py`` (and the ALOHA real-robot recorder, which
adds ``effort``); ``utils.py``'s EpisodicDataset reads ``attrs['sim']``, ``/observations/qpos``
and ``/action``::

    attrs sim                 True when recorded with the simulator
    /observations/qpos  (N, 3)   slave θ    (observation fields in rad)
    /observations/qvel  (N, 3)   slave θ̇   (observation fields in rad/s)
    /observations/effort (N, 3)  slave τ    (observation fields in N·m)
    /observations/images         empty: the bilateral robots have no cameras
    /action             (N, 9)   the action feature (master θ, θ̇, τ, or the slave command)

Values are float32, ACT's dataset dtype. The split of the observation into qpos / qvel /
effort follows the schema's units, not column names.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from .episodes import ExportPlan, Frames, iterate_frames
from .errors import ExportError
from .features import Feature
from .hdf5_common import episode_attrs, features_json, set_attrs, simulated

# ACT's observation datasets by the unit of the observation fields they hold.
UNIT_TO_KEY = {"rad": "qpos", "rad/s": "qvel", "N·m": "effort"}


def observation_split(state: Feature, schema_path: Path) -> dict[str, list[str]]:
    """``{"qpos": [theta fields], "qvel": [...], "effort": [...]}`` from the schema's units."""
    split: dict[str, list[str]] = {key: [] for key in UNIT_TO_KEY.values()}
    for f in state.fields:
        key = UNIT_TO_KEY.get(f.unit)
        if key is None:
            raise ExportError(
                f"{schema_path}: observation field {f.name} has unit {f.unit!r}; the ACT layout "
                f"needs each in one of {', '.join(UNIT_TO_KEY)}"
            )
        split[key].append(f.name)
    empty = [k for k, names in split.items() if not names]
    if empty:
        raise ExportError(f"{schema_path}: no observation field for ACT's {', '.join(empty)}")
    return split


def write_act(plan: ExportPlan, out: Path) -> dict[str, Any]:
    """Writes ``out/episode_<i>.hdf5`` per episode; returns what the manifest should say."""
    split = observation_split(plan.features.state, plan.schema.path)
    described = features_json(plan, {})
    lengths: list[int] = []
    for episode, frames in iterate_frames(plan):
        with h5py.File(out / f"episode_{episode.index}.hdf5", "w") as root:
            root.attrs["sim"] = simulated(plan, frames)
            _write_episode(root, plan, frames, split)
            set_attrs(root, episode_attrs(episode, len(frames)))
            root.attrs["fps"] = plan.rate_hz
            root.attrs["observation_fields"] = json.dumps(split)
            root.attrs["action_fields"] = json.dumps(plan.features.action.names)
            root.attrs["bilateral_features"] = described
            root.attrs["bilateral_schema"] = json.dumps(plan.schema.raw, ensure_ascii=False)
        lengths.append(len(frames))
    return {"format": "act", "files": "episode_<i>.hdf5", "frames": lengths}


def _write_episode(
    root: h5py.File, plan: ExportPlan, frames: Frames, split: dict[str, list[str]]
) -> None:
    """The observations and the action of one trial, float32 like ACT's recorder."""
    obs = root.create_group("observations")
    obs.create_group("images")
    for key, names in split.items():
        values = np.stack([np.asarray(frames.rows[n], dtype=np.float32) for n in names], axis=1)
        obs.create_dataset(key, data=values)
    action = plan.features.action.values(frames.rows).astype(np.float32)
    root.create_dataset("action", data=action)
