"""The robomimic export loaded by robomimic's own ``SequenceDataset``.

robomimic is not in onnx/requirements.txt (it pulls tensorboard and egl_probe, which builds
with cmake), so this runs only where ``robomimic`` imports and is skipped elsewhere.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from synthetic import ACTION, OBSERVATION, samples

dataset = pytest.importorskip(
    "robomimic.utils.dataset", reason="robomimic is not installed here (not in requirements)"
)
obs_utils = pytest.importorskip("robomimic.utils.obs_utils")


def test_sequence_dataset_reads_the_export(tmp_path: Path, demo_set: Path, export) -> None:
    out = tmp_path / "rm"
    status, _, stderr = export("robomimic", out, demo_set)
    assert status == 0, stderr
    keys = ["state", "condition", "status.mode"]
    obs_utils.initialize_obs_utils_with_obs_specs({"obs": {"low_dim": keys}})
    ds = dataset.SequenceDataset(
        str(out / "dataset.hdf5"),
        obs_keys=tuple(keys),
        dataset_keys=("actions", "rewards", "dones"),
        seq_length=10,
        hdf5_cache_mode="all",
        filter_by_attribute="success",
        load_next_obs=True,
    )
    assert len(ds) == 802
    item = ds[5]  # demo_0 (trial-000), frames 5 … 14
    a = samples(0, 401, False)
    want = np.stack([a[f][5:15] for f in ACTION], axis=1).astype(np.float32)
    np.testing.assert_allclose(item["actions"], want)
    np.testing.assert_allclose(item["obs"]["state"][0], [a[f][5] for f in OBSERVATION], rtol=1e-6)
    assert item["obs"]["status.mode"].shape == (10, 1)
