import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # bilateral_train
sys.path.insert(0, str(Path(__file__).resolve().parent))  # synthetic

from synthetic import write_dataset  # noqa: E402

torch.set_num_threads(1)


@pytest.fixture(scope="session")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_dataset(tmp_path_factory.mktemp("demo"))
