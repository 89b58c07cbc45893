"""The simulated height reference of the damped vertical channel (rins_core.aiding)."""

import numpy as np
from numpy.testing import assert_array_equal
import pytest

from rins_core.aiding import SimulatedHeightReference
from rins_core.ins_filter import FilterError
from rins_core.trajectory import Scenario


def test_references_at_their_samples_and_independent_of_chunking():
    sc = Scenario(height=12.0)
    ref = SimulatedHeightReference(sc, 100.0, 7, period=100, sigma=1.0)
    whole = ref.references(0, 10000)
    assert_array_equal(np.flatnonzero(~np.isnan(whole)) + 1, np.arange(100, 10001, 100))
    parts = np.concatenate([ref.references(k, min(k + 37, 10000)) for k in range(0, 10000, 37)])
    assert_array_equal(parts, whole)
    # Asked again (a retried chunk): the same values.
    assert_array_equal(ref.references(150, 450), whole[150:450])
    # Another seed, other noise; the same seed and another t0, the same noise.
    other = SimulatedHeightReference(sc, 100.0, 8, period=100, sigma=1.0).references(0, 10000)
    assert not np.array_equal(other[99::100], whole[99::100])
    shifted = SimulatedHeightReference(sc, 100.0, 7, period=100, sigma=1.0, t0=5.0)
    assert_array_equal(shifted.references(0, 10000), whole)


def test_reference_noise_statistics():
    n = 4000
    sigma = 2.0
    values = SimulatedHeightReference(Scenario(height=12.0), 10.0, 3, period=10,
                                      sigma=sigma).references(0, 10 * n)[9::10]
    assert values.shape == (n,)
    # Mean within 4 standard errors (sigma / sqrt(n) = 0.032 m); the sample standard
    # deviation within 4 of its standard errors (sigma / sqrt(2 n) = 0.022 m).
    assert abs(np.mean(values) - 12.0) < 4.0 * sigma / np.sqrt(n)
    assert abs(np.std(values) - sigma) < 4.0 * sigma / np.sqrt(2 * n)
    # White: the lag-one correlation within 4 / sqrt(n).
    d = values - values.mean()
    assert abs(np.dot(d[1:], d[:-1]) / np.dot(d, d)) < 4.0 / np.sqrt(n)


def test_validation():
    with pytest.raises(FilterError, match='period = 0'):
        SimulatedHeightReference(Scenario(), 100.0, 1, period=0, sigma=1.0)
