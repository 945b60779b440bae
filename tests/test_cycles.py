"""Phase segmentation: a cycle per revolution, hysteresis at boundaries, no twisting refused."""

import numpy as np
import pytest

from waistmodel.errors import InputError
from waistmodel.model.cycles import segment_cycles, twist_centre


def trial(periods, ax=70.0, ay=95.0, standing=150, lead_in=60, noise_mm=0.0, seed=0, tail=0.0):
    """Standing at the origin, a smooth radial lead-in to the front, then one revolution per
    entry of ``periods`` (samples), counter-clockwise from the front (+X), then ``tail`` of one
    more revolution. Returns x, y, standing flags and the true start index of every cycle."""
    centre = np.array([4.0, -3.0])
    u = np.linspace(0, 1, lead_in + 1)[1:]
    ease = u * u * (3 - 2 * u)
    parts = [np.zeros((standing, 2)), (centre + np.array([ax, 0.0])) * ease[:, None]]
    lengths = [int(p) for p in periods] + [round(periods[-1] * tail)]
    for period, n in zip([*periods, periods[-1]], lengths, strict=True):
        theta = 2 * np.pi * np.arange(n) / period
        parts.append(centre + np.column_stack([ax * np.cos(theta), ay * np.sin(theta)]))
    starts = standing + lead_in + np.cumsum([0, *lengths[:-2]])
    xy = np.vstack(parts)
    xy += np.random.default_rng(seed).normal(0, noise_mm, xy.shape)
    flags = np.arange(len(xy)) < standing
    return xy[:, 0], xy[:, 1], flags, starts


def test_one_cycle_per_revolution_starting_at_the_end_of_the_lead_in():
    periods = [300, 320, 290, 310, 305, 295]
    x, y, standing, starts = trial(periods, tail=0.4)
    seg = segment_cycles(x, y, standing)
    cycles = seg.cycles
    assert seg.direction == 1 and seg.n_complete == len(periods)
    # the lead-in (radial) is skipped: the first cycle starts within 2 % of a cycle of the front
    assert abs(cycles["start"].iloc[0] - starts[0]) <= 0.02 * periods[0]
    # later boundaries are where the phase passes the start direction again: within a sample
    assert np.abs(cycles["start"].to_numpy()[1 : len(periods)] - starts[1:]).max() <= 1
    # the truncated end stays in the table, marked incomplete
    assert len(cycles) == len(periods) + 1 and not cycles["complete"].iloc[-1]
    assert cycles["N"].iloc[-1] == pytest.approx(0.4 * periods[-1], abs=2)
    assert (cycles["stop"].to_numpy()[:-1] == cycles["start"].to_numpy()[1:]).all()


def test_frames_are_reported_inclusive_and_the_centre_is_the_mean_after_standing():
    x, y, standing, _ = trial([200] * 5)
    frames = np.arange(x.size) + 1000
    seg = segment_cycles(x, y, standing, frames)
    first = seg.cycles.iloc[0]
    assert first["start_frame"] == 1000 + first["start"]
    assert first["end_frame"] == 1000 + first["stop"] - 1
    assert (seg.centre_x_mm, seg.centre_y_mm) == twist_centre(x, y, standing)
    assert seg.centre_x_mm == pytest.approx(np.mean(x[~standing]))


def test_noise_dithering_across_a_boundary_does_not_start_extra_cycles():
    periods = [250] * 8
    # per-sample noise (3 mm) larger than the advance per sample near the boundary (~1.8 mm)
    x, y, standing, starts = trial(periods, noise_mm=3.0, seed=4, tail=0.3)
    centre = x[~standing].mean(), y[~standing].mean()
    naive = np.unwrap(np.arctan2(y - centre[1], x - centre[0]))[starts[0] :]
    turns = np.floor((naive - naive[0]) / (2 * np.pi))
    assert np.count_nonzero(np.diff(turns)) > len(periods)  # a plain crossing count overcounts
    seg = segment_cycles(x, y, standing)
    assert seg.n_complete == len(periods)
    assert np.abs(seg.cycles["start"].to_numpy()[1 : len(periods)] - starts[1:]).max() <= 6


def test_a_hurried_short_cycle_is_kept_as_its_own_row():
    periods = [300, 300, 150, 300, 300, 300]
    x, y, standing, _ = trial(periods)
    seg = segment_cycles(x, y, standing)
    found = seg.cycles["N"].to_numpy()[1:6]
    assert found.tolist() == pytest.approx([300, 150, 300, 300, 300], abs=1)


def test_clockwise_twisting_is_segmented_the_same_way():
    x, y, standing, starts = trial([240] * 6, tail=0.3)
    seg = segment_cycles(x, -y, standing)
    assert seg.direction == -1 and seg.n_complete == 6
    assert np.abs(seg.cycles["start"].to_numpy()[1:6] - starts[1:]).max() <= 1


def test_a_walking_trial_is_no_twisting():
    t = np.arange(1500) / 100.0
    walking = t > 2.0
    x = np.where(walking, 1000.0 * (t - 2.0), 0.0)  # 1 m/s forward
    y = np.where(walking, 25.0 * np.sin(2 * np.pi * 0.9 * t), 0.0)  # lateral sway
    with pytest.raises(InputError, match="no twisting"):
        segment_cycles(x, y, ~walking, source="walk.csv")


def test_a_pelvis_swinging_back_and_forth_is_no_twisting():
    t = np.arange(3000)
    swing = 2.5 * np.sin(2 * np.pi * t / 400)  # swings ±143° about the centre and back
    with pytest.raises(InputError, match="no twisting"):
        segment_cycles(80 * np.cos(swing), 80 * np.sin(swing))
    # with a slow net advance (3.75 revolutions) the swing is caught as going back and forth
    angle = swing + 2 * np.pi * 3.75 * t / t.size
    with pytest.raises(InputError, match=r"no twisting.*back and forth"):
        segment_cycles(80 * np.cos(angle), 80 * np.sin(angle))


def test_a_trial_ending_exactly_at_a_revolution_leaves_the_last_cycle_open():
    x, y, standing, _ = trial([240] * 6)
    seg = segment_cycles(x, y, standing)
    assert seg.n_complete == 5 and len(seg.cycles) == 6
    assert seg.cycles["N"].iloc[-1] == pytest.approx(240, abs=2)


def test_too_few_cycles_says_how_many_were_found():
    x, y, standing, _ = trial([300] * 3, tail=0.5)
    with pytest.raises(InputError, match="found 3 complete"):
        segment_cycles(x, y, standing, min_cycles=5, source="short.c3d")


def test_a_trial_that_only_stands_is_refused():
    flat = np.zeros(500)
    with pytest.raises(InputError, match="no twisting"):
        segment_cycles(flat, flat, np.ones(500, bool))
    with pytest.raises(InputError, match="no twisting"):
        segment_cycles(flat + np.random.default_rng(1).normal(0, 0.1, 500), flat)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"min_radius_fraction": 1.5}, "min_radius_fraction"),
        ({"max_reversal_deg": 0}, "max_reversal_deg"),
        ({"min_cycles": 0}, "min_cycles"),
    ],
)
def test_bad_parameters_are_refused(kwargs, match):
    """Refused once, where the model stage takes its settings; segment_cycles gets them checked."""
    from waistmodel.settings import stage_settings

    with pytest.raises(InputError, match=match):
        stage_settings("model", kwargs)


def test_nan_samples_are_refused():
    x, y, standing, _ = trial([200] * 3)
    x[400] = np.nan
    with pytest.raises(InputError, match="NaN"):
        segment_cycles(x, y, standing)


def test_arrays_of_different_lengths_are_refused_naming_the_source():
    with pytest.raises(InputError, match=r"^T01/pelvis: x_mm and y_mm must be 1-D arrays"):
        segment_cycles(np.zeros(10), np.zeros(9), source="T01/pelvis")
