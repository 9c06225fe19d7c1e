"""The LeRobot export loaded by LeRobot itself (``LeRobotDataset(repo_id, root=OUT)``).

LeRobot is not in onnx/requirements.txt (lerobot 0.4.4, the newest for Python 3.11, needs
torch < 2.11 and packaging < 26, which the training stack's exact pins exclude), so this test
runs only where ``lerobot`` imports — e.g. a scratch venv layered over .venv with
``pip install --no-deps lerobot==0.4.4`` and its dataset dependencies (see ../README.md) — and
is skipped elsewhere.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from synthetic import ACTION, COMMAND, OBSERVATION, samples

lerobot_dataset = pytest.importorskip(
    "lerobot.datasets.lerobot_dataset",
    reason="lerobot is not installed here (kept out of onnx/requirements.txt: its torch cap "
    "conflicts with the pinned training stack)",
)


def test_lerobot_dataset_loads_the_export(tmp_path: Path, demo_set: Path, export) -> None:
    out = tmp_path / "lerobot"
    status, _, stderr = export("lerobot", out, demo_set)
    assert status == 0, stderr
    ds = lerobot_dataset.LeRobotDataset("bilateral/demos", root=out)
    assert (ds.fps, ds.num_episodes, ds.num_frames) == (1000, 2, 802)
    item = ds[401 + 7]  # episode 1 (trial-002), frame 7
    assert int(item["episode_index"]) == 1 and int(item["frame_index"]) == 7
    a = samples(2, 401, False)
    np.testing.assert_array_equal(
        item["observation.state"].numpy(), np.array([a[f][7] for f in OBSERVATION], np.float32)
    )
    np.testing.assert_array_equal(
        item["action"].numpy(), np.array([a[f][7] for f in ACTION], np.float32)
    )
    assert item["task"].startswith("draw a line along the ruler")
    assert set(ds.meta.stats["action"]) >= {"mean", "std", "min", "max", "q01", "q99"}


def test_lerobot_action_chunks_at_50_hz(tmp_path: Path, auto_set: Path, export) -> None:
    out = tmp_path / "lerobot50"
    status, _, stderr = export("lerobot", out, auto_set, "--rate-hz", "50")
    assert status == 0, stderr
    chunk = [i / 50 for i in range(4)]
    ds = lerobot_dataset.LeRobotDataset(
        "bilateral/runs", root=out, delta_timestamps={"action": chunk}
    )
    item = ds[19]  # episode 0, frame 19 of 21: the last two steps of the chunk are padding
    a = samples(0, 401, True)
    want = np.array([[a[f][20 * (19 + i)] for f in COMMAND] for i in range(2)], np.float32)
    np.testing.assert_array_equal(item["action"].numpy()[:2], want)
    assert item["action_is_pad"].tolist() == [False, False, True, True]
