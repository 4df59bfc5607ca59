"""Designs checked against their defining properties, not against the code's output."""

import numpy as np
import pytest

from demcal.doe import (
    box_behnken,
    central_composite,
    plackett_burman,
    select_step,
    steepest_ascent_path,
    to_coded,
    to_natural,
)
from demcal.errors import InputError


@pytest.mark.parametrize("n", [8, 12, 16, 20, 24])
def test_pb_is_orthogonal_and_balanced(n):
    X = plackett_burman(n)
    assert X.shape == (n, n - 1)
    assert set(np.unique(X)) == {-1.0, 1.0}
    np.testing.assert_array_equal(X.T @ X, n * np.eye(n - 1))
    np.testing.assert_array_equal(X.sum(axis=0), np.zeros(n - 1))


def test_pb12_generator_cycled_and_row_of_minuses():
    X = plackett_burman(12)
    gen = [1, 1, -1, 1, 1, 1, -1, -1, -1, 1, -1]
    assert list(X[0]) == gen
    # row 2 = generator shifted one place to the right (last sign moves to the front)
    assert list(X[1]) == [gen[-1], *gen[:-1]]
    assert list(X[-1]) == [-1] * 11


def test_study_steel_design_is_pb12_first_six_columns():
    from importlib.resources import files

    import pandas as pd

    path = files("demcal") / "data" / "study2025" / "table06_pb_steel_runs.csv"
    with path.open() as fh:
        runs = pd.read_csv(fh)
    np.testing.assert_array_equal(runs[[f"x{i}" for i in range(1, 7)]].to_numpy(),
                                  plackett_burman(12)[:, :6])


@pytest.mark.parametrize("k,n_edge", [(3, 12), (4, 24), (5, 40), (6, 48), (7, 56)])
def test_bbd_sizes_levels_and_quadratic_estimability(k, n_edge):
    D = box_behnken(k, center_points=3)
    assert D.shape == (n_edge + 3, k)
    assert set(np.unique(D)) == {-1.0, 0.0, 1.0}
    np.testing.assert_array_equal(D[-3:], 0)
    np.testing.assert_allclose(D.sum(axis=0), 0)
    # no corner points: each non-centre run has k - 2 (pairs) or k - 3 (triples) zeros
    # full quadratic model matrix built by hand must have full column rank
    cols = [np.ones(len(D))] + [D[:, i] for i in range(k)]
    cols += [D[:, i] * D[:, j] for i in range(k) for j in range(i + 1, k)]
    cols += [D[:, i] ** 2 for i in range(k)]
    M = np.column_stack(cols)
    assert np.linalg.matrix_rank(M) == M.shape[1]


def test_bbd3_is_the_textbook_design():
    D = box_behnken(3, center_points=0)
    expected = set()
    for a, b in [(0, 1), (0, 2), (1, 2)]:
        for s in [(-1, -1), (1, -1), (-1, 1), (1, 1)]:
            r = [0, 0, 0]
            r[a], r[b] = s
            expected.add(tuple(r))
    assert {tuple(r) for r in D.astype(int)} == expected


def test_ccd_rotatable_alpha_and_counts():
    D = central_composite(3, center_points=6, alpha="rotatable")
    assert D.shape == (8 + 6 + 6, 3)
    assert np.isclose(np.abs(D).max(), 8 ** 0.25)
    F = central_composite(2, center_points=1, alpha="face")
    assert np.abs(F).max() == 1.0 and F.shape == (9, 2)


def test_coding_round_trip_and_values():
    low, high = np.array([0.372, 0.063]), np.array([0.572, 0.163])
    np.testing.assert_allclose(to_coded([[0.472, 0.163]], low, high), [[0.0, 1.0]])
    x = np.array([[0.4, 0.1], [0.5, 0.07]])
    np.testing.assert_allclose(to_natural(to_coded(x, low, high), low, high), x)
    with pytest.raises(InputError):
        to_coded(x, high, low)


def test_steepest_ascent_steps_proportional_to_coef_times_half_range():
    b = np.array([2.0, -1.0, 0.5])
    h = np.array([0.1, 0.1, 0.05])
    c = np.array([0.472, 0.494, 0.113])
    df = steepest_ascent_path(b, c, h, n_steps=4, start=1)
    pts = df[["x1", "x2", "x3"]].to_numpy()
    step = np.diff(pts, axis=0)
    np.testing.assert_allclose(step, np.tile([0.1, -0.05, 0.0125], (3, 1)))
    np.testing.assert_allclose(pts[0], c + [0.1, -0.05, 0.0125])
    down = steepest_ascent_path(b, c, h, n_steps=2, sign=-1, start=1)
    np.testing.assert_allclose(down[["x1"]].to_numpy()[0], [0.372])


def test_select_step():
    assert select_step([29.53, 31.07, 28.88, 32.38], 28.30) == 2
    with pytest.raises(InputError):
        select_step([], 1.0)


def test_stop_rule_on_distance_to_target():
    from demcal.doe import stop_index, walk_path

    assert stop_index([25.0, 26.5], 28.3) is None  # still approaching
    assert stop_index([25.0, 27.9, 29.5], 28.3) == 1  # passed the target: keep the nearest
    assert stop_index([25.0, 27.9, 29.5], 28.3, patience=2) is None
    assert stop_index([25.0, 28.25], 28.3, tol=0.1) == 1
    path = steepest_ascent_path([1.0], [0.0], [1.0], n_steps=10)
    calls = []

    def f(row):
        calls.append(row["x1"])
        return 25 + row["x1"]

    resp, k = walk_path(path, f, 28.3)
    assert k == 3 and len(calls) == 5  # x1 = 0..4: 4 is farther than 3, stop there
