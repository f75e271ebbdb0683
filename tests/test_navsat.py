"""The navsat transform: exact WGS84 to local ENU, the datum, the lever arm, bad fixes."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest

from fsai.estimation.navsat import NavSatConfig, NavSatTransform, base_link_position
from fsai.msgs import GnssFix


def _fix(lat: float, lon: float, alt: float = 150.0, t: float = 0.0, fix: bool = True) -> GnssFix:
    return GnssFix(t, "gnss_link", lat, lon, alt, fix, 0.02)


def test_first_good_fix_is_the_datum():
    nav = NavSatTransform()
    assert nav.to_local(_fix(52.0, -1.0, fix=False)) is None
    first = nav.to_local(_fix(52.0786, -1.0169))
    assert nav.datum == (52.0786, -1.0169, 150.0)
    assert (first.east_m, first.north_m, first.up_m) == pytest.approx((0, 0, 0), abs=1e-9)
    assert nav.stats == {"accepted": 1, "no_fix": 1, "non_finite": 0, "bad_sigma": 0,
                         "bad_altitude": 0, "too_far": 0}  # fmt: skip


def test_configured_datum_and_exact_geodesy():
    nav = NavSatTransform(NavSatConfig(datum_from_first_fix=False))
    # 1 km north and 1 km east of Silverstone, computed by pymap3d's inverse
    lat, lon, alt = pymap3d.enu2geodetic(1000.0, 1000.0, 0.0, 52.0786, -1.0169, 150.0)
    local = nav.to_local(_fix(lat, lon, alt))
    assert (local.east_m, local.north_m, local.up_m) == pytest.approx((1000, 1000, 0), abs=1e-6)
    # one degree of latitude here is 111.26 km on WGS84, not the sphere's 111.19 km
    lat1 = nav.to_local(_fix(52.0786 + 0.01, -1.0169))
    assert lat1.north_m == pytest.approx(1112.6, abs=0.5)
    lat2, lon2, _ = nav.geodetic(np.array([0.0, 10.0]), np.array([0.0, 5.0]), np.zeros(2))
    assert lat2[0] == pytest.approx(52.0786) and lon2[1] > -1.0169


@pytest.mark.parametrize(
    "fix, reason",
    [
        (_fix(math.nan, -1.0169), "non_finite"),
        (_fix(52.0786, -1.0169, alt=20000.0), "bad_altitude"),
        (_fix(53.0786, -1.0169), "too_far"),
        (GnssFix(0.0, "gnss_link", 52.0786, -1.0169, 150.0, True, -1.0), "bad_sigma"),
        (GnssFix(0.0, "gnss_link", 52.0786, -1.0169, 150.0, True, math.inf), "bad_sigma"),
    ],
)
def test_implausible_fixes_are_rejected_and_counted(fix: GnssFix, reason: str):
    nav = NavSatTransform(NavSatConfig(datum_from_first_fix=False))
    assert nav.to_local(fix) is None
    assert nav.stats[reason] == 1 and nav.stats["accepted"] == 0


def test_lever_arm_is_taken_off_with_the_heading():
    x, y = base_link_position(10.0, 20.0, math.pi / 2, (0.4, 0.0))
    assert (x, y) == pytest.approx((10.0, 19.6))
    x, y = base_link_position(0.0, 0.0, math.pi, (0.4, 0.1))
    assert (x, y) == pytest.approx((0.4, 0.1))


def test_no_datum_yet_is_a_clear_error():
    with pytest.raises(RuntimeError, match="no datum"):
        NavSatTransform().enu(52.0, -1.0, 0.0)
