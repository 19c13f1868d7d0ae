"""rctcert.ties: worst cases chosen by position among values equal to 12 digits."""

from __future__ import annotations

import numpy as np

from rctcert.ties import worst_first, worst_index


def test_last_bit_differences_do_not_choose_the_witness() -> None:
    base = 0.030690402661815223
    values = np.array([0.01, base, np.nextafter(base, 1.0), 0.02])
    assert int(worst_index(values)) == 1  # plain argmax says 2
    assert int(np.argmax(values)) == 2
    assert int(worst_index(-values, largest=False)) == 1


def test_real_differences_still_win() -> None:
    values = np.array([1.0, 1.0 + 1e-9, 0.5])
    assert int(worst_index(values)) == 1
    assert list(worst_first(values)) == [1, 0, 2]


def test_ranking_matches_a_stable_sort_where_there_are_no_ties() -> None:
    rng = np.random.default_rng(3)
    values = rng.normal(size=1000)
    assert list(worst_first(values)) == list(np.argsort(-values, kind="stable"))
    assert list(worst_first(values, largest=False)) == list(np.argsort(values, kind="stable"))


def test_along_an_axis_and_with_nan() -> None:
    m = np.array([[1.0, 3.0, 3.0 * (1 + 1e-15)], [np.nan, 2.0, 1.0]])
    assert list(worst_index(m, axis=1)) == [1, 1]
    assert list(worst_index(m, largest=False, axis=1)) == [0, 2]
    assert int(worst_index(np.array([np.nan, np.inf, 1.0]))) == 1
