"""Comparing recordings read back after a conversion (tests of vind convert)."""

from __future__ import annotations

import numpy as np

from vind.interop import Recording

__all__ = ["assert_same"]


def assert_same(a: Recording, b: Recording, *, receive: tuple[str, ...] = ()) -> None:
    """Every stream and GNSS batch equal to the bit (NaN where NaN), and the receive times of
    the ``receive`` topics."""
    assert sorted(a.streams) == sorted(b.streams)
    assert sorted(a.gnss) == sorted(b.gnss)
    for name, x in a.streams.items():
        y = b.streams[name]
        assert (x.kind, x.frame_id, x.source_id) == (y.kind, y.frame_id, y.source_id), name
        for f in ("stamps_ns", "values", "covariance", "mask"):
            assert np.array_equal(getattr(x, f), getattr(y, f), equal_nan=True), (name, f)
    for name, g in a.gnss.items():
        h = b.gnss[name]
        assert g.frame_id == h.frame_id
        for f in ("stamps_ns", "lat_lon_alt", "covariance_enu", "status"):
            assert np.array_equal(getattr(g, f), getattr(h, f)), (name, f)
    for topic in receive:
        ra = a.receive_stamps_ns[topic]
        rb = b.receive_stamps_ns.get(topic)
        if rb is None:  # a Vind recording keeps them per stream
            rb = next(v for k, v in b.receive_stamps_ns.items() if k.startswith(topic + "#"))
        assert np.array_equal(ra, rb), topic
