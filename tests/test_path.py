"""The reference path (Eqs. 3–5): time split, feature points, the sphere, derivatives."""

import itertools

import numpy as np
import pytest

from waistmodel.errors import InputError
from waistmodel.model.features import feature_points
from waistmodel.waistpath import FEATURE_NAMES, ReferencePath, time_split

CASES = [
    (78.0, 102.5, 1100.0, 40.0, 1.0),
    (60.0, 45.0, 900.0, 25.0, 0.5),
    (30.0, 90.0, 800.0, 60.0, 3.0),
]


@pytest.mark.parametrize(("duration", "kt"), [(40.0, 1.0), (10.0, 0.2), (33.0, 3.9)])
def test_time_split_meets_its_two_definitions(duration, kt):
    t1, t2 = time_split(duration, kt)
    assert t1 + t2 == pytest.approx(duration)
    assert 4 * t1 / t2 == pytest.approx(kt)
    assert 0 < t1 < t2


@pytest.mark.parametrize(("duration", "kt"), [(0.0, 1.0), (-5.0, 1.0), (40.0, 0.0), (40.0, 4.0)])
def test_time_split_refuses_bad_values(duration, kt):
    with pytest.raises(InputError, match=r"duration_s|kt"):
        time_split(duration, kt)


@pytest.mark.parametrize("case", CASES)
def test_path_passes_the_feature_points_at_the_via_times(case):
    ref = ReferencePath(*case)
    expected = feature_points(*case[:3])
    positions = ref.evaluate(ref.via_times_s)
    for name, position in zip(FEATURE_NAMES, positions, strict=True):
        np.testing.assert_allclose(position, expected[name], atol=1e-9)
    assert ref.via_times_s[1] == pytest.approx(ref.t1_s)
    assert ref.via_times_s[-2] == pytest.approx(ref.t2_s)


@pytest.mark.parametrize("case", CASES)
def test_path_lies_on_the_leg_sphere_and_the_ellipse(case):
    ax, ay, leg, duration, _kt = case
    ref = ReferencePath(*case)
    t = np.linspace(0.0, duration, 2001)
    p = ref.evaluate(t)
    np.testing.assert_allclose(
        np.linalg.norm(p + np.array([0.0, 0.0, leg]), axis=1), leg, rtol=1e-12
    )
    ring = (t > ref.t1_s) & (t <= ref.t2_s)
    np.testing.assert_allclose((p[ring, 0] / ax) ** 2 + (p[ring, 1] / ay) ** 2, 1.0, atol=1e-12)
    lines = ~ring
    np.testing.assert_allclose(p[lines, 1], 0.0, atol=1e-12)


def test_twist_is_counter_clockwise_front_left_back_right():
    ref = ReferencePath(*CASES[0])
    p = ref.evaluate(ref.via_times_s[1:5])
    assert p[0, 0] > 0 and p[1, 1] > 0 and p[2, 0] < 0 and p[3, 1] < 0


@pytest.mark.parametrize("case", CASES)
def test_velocity_and_acceleration_match_finite_differences(case):
    ref = ReferencePath(*case)
    edges = [0.0, ref.t1_s, ref.t2_s, ref.duration_s]
    h = 1e-4
    for a, b in itertools.pairwise(edges):
        t = np.linspace(a + 10 * h, b - 10 * h, 37)
        plus, minus, mid = ref.evaluate(t + h), ref.evaluate(t - h), ref.evaluate(t)
        np.testing.assert_allclose(ref.evaluate(t, 1), (plus - minus) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(ref.evaluate(t, 2), (plus - 2 * mid + minus) / h**2, atol=2e-4)


def test_corners_have_one_sided_velocities():
    ax, ay, _leg, duration, kt = CASES[0]
    ref = ReferencePath(*CASES[0])
    t1, t2 = time_split(duration, kt)
    left = ref.evaluate(t1, 1, side="left")[0]
    right = ref.evaluate(t1, 1, side="right")[0]
    assert left[:2] == pytest.approx([ax / t1, 0.0])
    assert right[:2] == pytest.approx([0.0, ay * 2 * np.pi / (t2 - t1)])
    back = ref.evaluate(t2, 1, side="right")[0]
    assert back[:2] == pytest.approx([-ax / t1, 0.0])


def test_bad_requests_are_refused():
    ref = ReferencePath(*CASES[0])
    with pytest.raises(InputError, match="t_s"):
        ref.evaluate([41.0])
    with pytest.raises(InputError, match="nu"):
        ref.evaluate([1.0], nu=3)
    with pytest.raises(InputError, match="side"):
        ref.evaluate([1.0], side="middle")
    with pytest.raises(InputError, match="ax_mm"):
        ReferencePath(-1.0, 10.0, 900.0, 40.0)
    with pytest.raises(InputError, match="leg length"):
        ReferencePath(80.0, 1200.0, 900.0, 40.0)
    with pytest.raises(InputError, match="duration_s"):
        ReferencePath(80.0, 100.0, 900.0, 0.0)
