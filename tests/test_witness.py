"""Bound.at is a Witness: the certificate's ``at`` form round-trips, and nothing else fits."""

from __future__ import annotations

import pytest

from rctcert.bounds.constants import Witness


def test_round_trip_keeps_the_certificates_key_order() -> None:
    d = {"sample": 7, "q": {"a": 0.1, "b": -0.2}, "block": ["a", "b"],
         "qdot": {"a": 1.0, "b": -1.0}, "payload_offset": [0.0, 0.05, 0.0],
         "payload_mass": 2.0, "mass_scale": 1.2}
    w = Witness.from_dict(d)
    assert w.block == ("a", "b") and w.payload_offset == (0.0, 0.05, 0.0)
    assert w.to_dict() == d and list(w.to_dict()) == list(d)
    assert list(w.configuration(("b", "a"))) == [-0.2, 0.1]


def test_absent_fields_are_left_out_and_unknown_ones_refused() -> None:
    assert Witness.from_dict({"sample": 0, "q": {"a": 0.0}}).to_dict() == {"sample": 0,
                                                                           "q": {"a": 0.0}}
    with pytest.raises(ValueError, match="payload_frame"):
        Witness.from_dict({"sample": 0, "q": {}, "payload_frame": "tool0"})
