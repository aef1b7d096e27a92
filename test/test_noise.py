"""The fluctuations of Eq1 drawn in pieces on all cores (core/noise.py): the same kicks
on one thread and two, the old stream below the split, and N(0, std) statistics."""
from __future__ import annotations

import numpy as np
import pytest

from ped_sim_ros.core.noise import MAX_PIECES, PIECE_ROWS, SPLIT_MIN, Fluctuations, pieces


def test_pieces_depend_on_the_rows_only():
    assert pieces(SPLIT_MIN - 1) == 1
    assert pieces(SPLIT_MIN) == 2
    assert pieces(10_000) == 2
    assert pieces(100_000) == MAX_PIECES
    for n in range(SPLIT_MIN, 40_000, 997):
        assert n // pieces(n) >= PIECE_ROWS        # every piece amortises its generator


@pytest.mark.parametrize("n", [1, 500, SPLIT_MIN - 1])
def test_below_the_split_the_kicks_are_numpys_stream(n):
    """A crowd below SPLIT_MIN gets exactly what rng.normal(0, std, (n, 2)) gave before
    the split existed, so every scenario's seeded results stay as they were."""
    got = Fluctuations(np.random.default_rng(5)).draw(n, 0.07, threads=2)
    want = np.random.default_rng(5).normal(0.0, 0.07, (n, 2))
    assert np.array_equal(got, want)


@pytest.mark.parametrize("n", [SPLIT_MIN, 10_000, 3 * PIECE_ROWS + 1, 100_000])
def test_one_thread_and_two_draw_the_same_kicks(n):
    a = Fluctuations(np.random.default_rng(9))
    b = Fluctuations(np.random.default_rng(9))
    for _ in range(3):                             # the streams advance alike
        x = a.draw(n, 0.1, threads=1).copy()
        y = b.draw(n, 0.1, threads=2)
        assert np.array_equal(x, y)
    # piece 0 is the simulation's own generator: its rows continue numpy's stream
    lo = n // pieces(n)
    ref = np.random.default_rng(9).normal(0.0, 0.1, (lo, 2))
    first = Fluctuations(np.random.default_rng(9)).draw(n, 0.1, threads=2)
    assert np.array_equal(first[:lo], ref)


def test_the_kicks_are_normal_with_the_given_spread_and_independent_pieces():
    """400,000 numbers: mean within 5 standard errors of 0 (5 std / sqrt(N)), standard
    deviation within 5 standard errors (std / sqrt(2N)), excess kurtosis within 5 of
    its standard errors (sqrt(24 / N)); the pieces' streams are not copies of each
    other: the correlation of two pieces is within 5 / sqrt(rows) of 0 (a copied or
    shifted stream would give 1)."""
    std, n = 0.3, 200_000
    f = Fluctuations(np.random.default_rng(11))
    x = f.draw(n, std, threads=2).ravel()
    N = x.size
    assert abs(x.mean()) < 5 * std / np.sqrt(N)
    assert abs(x.std() - std) < 5 * std / np.sqrt(2 * N)
    kurt = np.mean((x / x.std()) ** 4) - 3.0
    assert abs(kurt) < 5 * np.sqrt(24.0 / N)
    P = pieces(n)
    rows = f.draw(n, std, threads=2)[: (n // P) * P, 0].reshape(P, -1)
    for k in range(1, P):
        r = np.corrcoef(rows[0], rows[k])[0, 1]
        assert abs(r) < 5 / np.sqrt(rows.shape[1])
