"""Waist labels as other labs decorate them: suffixes, prefixes, the side after the landmark.

OpenCap writes ``r.ASIS_study``, ezc3d's Vicon test file ``ASISl``/``PSISr``; other labs add
``_1``, ``-Marker``, ``Subject:`` or a ``*``. A label is cut into tokens (at separators and case
changes) and names a waist role when a side token and a landmark token stand side by side, or a
word is a waist marker's name; extra tokens are ignored, and a label or a role that is ambiguous
is not guessed.
"""

from __future__ import annotations

import numpy as np
import pytest

from c3dfiles import write_c3d
from waistmodel.errors import InputError
from waistmodel.ingest.inspect import inspect_file
from waistmodel.labels import decorated_waist_roles, find_trunk_markers, find_waist_roles

CORNERS = ("front_left", "front_right", "back_left", "back_right")


@pytest.mark.parametrize(
    "labels",
    [
        ["r.ASIS_study", "L.ASIS_study", "r.PSIS_study", "L.PSIS_study"],  # OpenCap
        ["ASISr", "ASISl", "PSISr", "PSISl"],  # ezc3d's Vicon.c3d: the side after
        ["RASI_1", "LASI_1", "RPSI_1", "LPSI_1"],
        ["RASI-Marker", "LASI-Marker", "RPSI-Marker", "LPSI-Marker"],
        ["RASI*", "LASI*", "RPSI*", "LPSI*"],
        ["Right_ASIS", "Left_ASIS", "Right_PSIS", "Left_PSIS"],
        ["RightAsis", "LeftAsis", "RightPsis", "LeftPsis"],
        ["R_IAS_1", "L_IAS_1", "R_IPS_1", "L_IPS_1"],
        ["ASIS_R", "ASIS_L", "PSIS_R", "PSIS_L"],
    ],
)
def test_decorated_corner_labels_are_found(labels):
    found = find_waist_roles([*labels, "C7_study", "r_knee_study", "*12"])
    assert found == dict(
        zip(("front_right", "front_left", "back_right", "back_left"), labels, strict=True)
    )


def test_a_shared_subject_prefix_and_a_suffix_together():
    labels = ["Subject:RASI_1", "Subject:LASI_1", "Subject:RPSI_1", "Subject:LPSI_1"]
    assert find_waist_roles(labels)["front_left"] == "Subject:LASI_1"


def test_decorated_sacral_labels_make_the_three_marker_pelvis():
    found = find_waist_roles(["LASI_1", "RASI_1", "SACR_1", "LKNE"])
    assert found == {"front_left": "LASI_1", "front_right": "RASI_1", "sacrum": "SACR_1"}
    assert decorated_waist_roles("V.Sacral_study") == {"sacrum"}
    # a sided sacral label is not the single sacral marker
    assert decorated_waist_roles("L.Sacral") == set()


def test_exact_names_win_over_decorated_ones():
    """A role some label names exactly takes that label; the decorated ones are not consulted."""
    labels = ["LASI", "RASI", "LPSI", "RPSI", "LASI_virtual", "RPSI_old"]
    assert find_waist_roles(labels) == dict(zip(CORNERS, labels[:4], strict=True))


def test_two_decorated_labels_for_one_role_are_refused_not_guessed():
    labels = ["LASI_1", "LASI_2", "RASI_1", "LPSI_1", "RPSI_1"]
    with pytest.raises(InputError, match="'LASI_1' and 'LASI_2' all match the waist role"):
        find_waist_roles(labels, source="f.c3d")


def test_a_label_naming_two_roles_plays_neither():
    labels = ["L_ASIS_to_R_ASIS", "RASI_1", "LPSI_1", "RPSI_1"]
    assert decorated_waist_roles(labels[0]) == {"front_left", "front_right"}
    with pytest.raises(InputError, match="waist markers incomplete") as caught:
        find_waist_roles(labels, source="f.c3d")
    assert "front_left (LASI" in str(caught.value)


@pytest.mark.parametrize(
    "label",
    [
        "Lips",  # a face marker, not L_IPS
        "Upper_Lips",
        "midASIS",  # no side
        "ASIS_mid",
        "Left_Knee",  # LEFT alone is not the cross layout's waist marker
        "R.Shoulder.Back",
        "RHJC_study",
        "Pelvis",
        "*LASI",  # unlabelled
        "LTHI",
    ],
)
def test_no_false_matches(label):
    assert decorated_waist_roles(label) == set()


def test_waist_names_of_the_cross_layout_need_the_word_waist():
    assert decorated_waist_roles("Waist_Front_1") == {"front"}
    assert decorated_waist_roles("Front_Head") == set()


def test_trunk_markers_among_decorations_but_not_common_words():
    labels = ["C7_study", "r_shoulder_study", "Femur_Head", "R_Femur_Neck", "Top.Head", "T10-1"]
    assert find_trunk_markers(labels) == ["C7_study", "r_shoulder_study", "Top.Head", "T10-1"]


def test_inspect_finds_a_decorated_c3d_pelvis_and_its_vertical(tmp_path):
    """A file named as ezc3d's Vicon test file names its pelvis (side after the landmark), with
    decorated ankles and trunk: the corners are found, and the vertical +z."""
    labels = ["ASISl", "ASISr", "PSISl", "PSISr", "LANK", "RANK", "C7_1"]
    pelvis_mm = [[100, 120, 950], [100, -120, 950], [-60, 50, 970], [-60, -50, 970]]
    ankles_c7_mm = [[0, 100, 80], [0, -100, 80], [-50, 0, 1450]]
    base_mm = np.array([*pelvis_mm, *ankles_c7_mm], dtype=float)
    rng = np.random.default_rng(7)
    points = base_mm + rng.normal(0, 1.0, (300, len(labels), 3))
    path = write_c3d(tmp_path / "vicon_style.c3d", labels, points)
    result = inspect_file(path)
    assert result["waist_markers"] == dict(zip(CORNERS, labels[:4], strict=True))
    assert result["pelvis_layout"] == "corners"
    assert result["up_lab"] == "+z"
    assert (
        result["up_source"] == "pelvis markers' plane; leg markers below; trunk/head markers above"
    )
