"""Per-feature statistics in LeRobot's layout (``min, max, mean, std, count, q01 … q99``).

LeRobot normalises a policy's inputs and outputs with these (mean/std, min/max or the
quantiles), per episode in the episodes parquet and over the whole dataset in
``meta/stats.json``. Values are computed exactly and NaN-aware (a condition the task lacks is
NaN in that episode's rows); ``count`` is the number of frames, as LeRobot counts it.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np

# LeRobot's DEFAULT_QUANTILES and the keys it names them by (q01, q10, q50, q90, q99).
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
QUANTILE_KEYS = tuple(f"q{round(q * 100):02d}" for q in QUANTILES)
STAT_KEYS = ("min", "max", "mean", "std", "count", *QUANTILE_KEYS)

Stats = dict[str, np.ndarray]


def feature_stats(values: np.ndarray) -> Stats:
    """Statistics over axis 0; a scalar feature's have shape ``(1,)`` like LeRobot's."""
    table = values.reshape(len(values), -1)
    as_float = table.astype(np.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # an all-NaN column gives NaN
        if table.dtype.kind == "f":
            low, high = np.nanmin(as_float, axis=0), np.nanmax(as_float, axis=0)
        else:
            low, high = table.min(axis=0), table.max(axis=0)
        stats: Stats = {
            "min": low,
            "max": high,
            "mean": np.nanmean(as_float, axis=0),
            "std": np.nanstd(as_float, axis=0),
            "count": np.array([len(values)], dtype=np.int64),
        }
        quantiles = np.nanquantile(as_float, QUANTILES, axis=0)
    for key, q in zip(QUANTILE_KEYS, quantiles, strict=True):
        stats[key] = q
    return stats


def dataset_stats(chunks: Sequence[np.ndarray]) -> Stats:
    """The whole dataset's statistics, exact: over the concatenated episodes."""
    return feature_stats(np.concatenate(chunks, axis=0))


def to_json(stats: Stats) -> dict[str, list[float | int]]:
    """Lists for JSON (LeRobot's ``stats.json`` holds plain lists per statistic)."""
    return {key: stats[key].tolist() for key in STAT_KEYS}
