"""The line reduction of the long figures keeps what the drawing of the line shows."""

import numpy as np

from rins_bringup.plots import line_envelope


def test_a_short_line_is_drawn_as_it_is() -> None:
    x = np.arange(400.0)
    y = np.sin(x)
    rx, ry = line_envelope(x, y, buckets=100)
    assert rx is x and ry is y


def test_every_bucket_keeps_its_first_lowest_highest_and_last_point() -> None:
    rng = np.random.default_rng(3)
    n, buckets = 259_201, 4096  # a 72 h run at 1 Hz, with the point at t = 0
    x = np.arange(n) / 3600.0
    y = np.cumsum(rng.standard_normal(n))
    rx, ry = line_envelope(x, y, buckets=buckets)
    assert np.all(np.diff(rx) > 0.0)  # in time order, no point twice
    assert rx.shape[0] <= 4 * buckets
    size = -(-n // buckets)
    for start in range(0, n, size):
        part = slice(start, min(start + size, n))
        inside = (rx >= x[part][0]) & (rx <= x[part][-1])
        kept = ry[inside]
        # The bucket's own values, exactly: the strokes of its pixel column and the limits.
        assert kept[0] == y[part][0] and kept[-1] == y[part][-1]
        assert kept.min() == y[part].min() and kept.max() == y[part].max()
    assert (rx[0], rx[-1], ry.min(), ry.max()) == (x[0], x[-1], y.min(), y.max())


def test_a_gap_stays_a_gap() -> None:
    y = np.ones(100_000)
    y[50_000] = np.nan
    _, ry = line_envelope(np.arange(100_000.0), y, buckets=1000)
    assert np.count_nonzero(np.isnan(ry)) == 1
