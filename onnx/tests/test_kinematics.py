"""kinematics.shift_height: a demonstration moved up or down keeps its tip path (moved by the
shift), its tip velocity and its tip force, for both arms, and undoes itself."""

from __future__ import annotations

import numpy as np
import pytest

from bilateral_train.kinematics import jacobian, shift_height, tip


def motion(n: int = 500, seed: int = 0) -> np.ndarray:
    """18 values around the writing postures (θ2 0 … 0.2, θ3 0.1 … 0.4 rad)."""
    rng = np.random.default_rng(seed)
    values = np.zeros((n, 18))
    for arm in (0, 9):
        values[:, arm:arm + 3] = np.stack((rng.uniform(-0.1, 0.1, n), rng.uniform(0.0, 0.2, n),
                                           rng.uniform(0.1, 0.4, n)), axis=1)
        values[:, arm + 3:arm + 6] = rng.normal(0.0, 0.5, (n, 3))
        values[:, arm + 6:arm + 9] = rng.normal(0.0, 0.05, (n, 3))
    return values


def tip_velocity(values: np.ndarray, arm: int) -> np.ndarray:
    return np.einsum("nij,nj->ni", jacobian(values[:, arm:arm + 3]), values[:, arm + 3:arm + 6])


def tip_force(values: np.ndarray, arm: int) -> np.ndarray:
    transposed = np.swapaxes(jacobian(values[:, arm:arm + 3]), -1, -2)
    return np.linalg.solve(transposed, values[:, arm + 6:arm + 9, None])[..., 0]


@pytest.mark.parametrize("arm", [0, 9], ids=["slave", "master"])
def test_a_shift_moves_the_tip_along_z_and_keeps_its_velocity_and_force(arm: int) -> None:
    values = motion()
    shift = np.random.default_rng(1).uniform(-0.01, 0.01, len(values))
    moved = shift_height(values, shift)
    offset = tip(moved[:, arm:arm + 3]) - tip(values[:, arm:arm + 3])
    np.testing.assert_allclose(offset, np.stack((0 * shift, 0 * shift, shift), axis=1), atol=1e-12)
    np.testing.assert_allclose(tip_velocity(moved, arm), tip_velocity(values, arm), atol=1e-12)
    np.testing.assert_allclose(tip_force(moved, arm), tip_force(values, arm), atol=1e-12)
    np.testing.assert_array_equal(moved[:, arm], values[:, arm])  # θ1: the azimuth stays
    assert np.abs(moved[:, arm + 1] - values[:, arm + 1]).max() > 0.01  # the elbow did move


def test_no_shift_is_the_identity_and_a_shift_back_undoes_it() -> None:
    values = motion()
    np.testing.assert_allclose(shift_height(values, 0.0), values, atol=1e-14)
    moved = shift_height(values, 0.008)
    np.testing.assert_allclose(shift_height(moved, -0.008), values, atol=1e-12)


def test_a_shift_out_of_reach_is_refused() -> None:
    values = motion(4)
    with pytest.raises(ValueError, match="out of the arm's reach"):
        shift_height(values, -0.2)
