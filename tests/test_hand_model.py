"""Hand model files: the defaults load, and every kind of bad file names the file and the key."""

import re
from pathlib import Path

import numpy as np
import pytest

from app.errors import ModelError
from app.hands.model import MODELS_DIR, available_models, load_hand

SOURCE = (MODELS_DIR / "fps_hand" / "hand.toml").read_text()


def test_default_models_load_with_their_documented_ranges(human, robot):
    assert {"human_default", "fps_hand"} <= set(available_models())
    assert human.kind == "human" and robot.kind == "robot"
    np.testing.assert_allclose(np.degrees(human.limits[4:8]), [[-30, 30], [-90, 20], [-100, 0], [-70, 30]])
    np.testing.assert_allclose(np.degrees(robot.limits[4:8]), [[-20, 20], [-90, 90], [-36, 31], [-90, 90]])
    assert human.fingers[1].lengths == pytest.approx((0.0501, 0.0270, 0.0183))  # 0.265/0.143/0.097 x 189 mm


def test_robot_differs_from_human_in_size_and_ratios(human, robot):
    h = np.array([f.lengths for f in human.fingers])
    r = np.array([f.lengths for f in robot.fingers])
    assert r.sum() > 1.1 * h.sum()
    ratios_h, ratios_r = h[:, 2] / h[:, 0], r[:, 2] / r[:, 0]
    assert np.all(np.abs(ratios_r - ratios_h) > 0.08)  # distal / proximal phalanx, every finger


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "hand.toml"
    path.write_text(text)
    return path


def _head(text: str) -> str:
    """The top-level keys only (everything before the first [[finger]])."""
    return text.split("[[finger]]")[0]


def _drop_finger(text: str, name: str) -> str:
    blocks = text.split("[[finger]]")
    return "[[finger]]".join(b for b in blocks if f'name = "{name}"' not in b)


@pytest.mark.parametrize(
    ("edit", "key", "message"),
    [
        (lambda s: _drop_finger(s, "ring"), "finger", "missing ring"),
        (
            lambda s: s.replace("lengths_mm = [50.0, 34.0, 26.0]", "lengths_mm = [50.0, 34.0]", 1),
            "finger.index.lengths_mm",
            "expected 3 numbers, got 2",
        ),
        (
            lambda s: s.replace("[-36.0, 31.0]", "[31.0, -36.0]", 1),
            "finger.thumb.limits_deg.pip",
            "lo must be below hi",
        ),
        (
            lambda s: s.replace("lengths_mm = [55.0, 38.0, 26.0]", "lengths_mm = [55.0, 0.0, 26.0]", 1),
            "finger.thumb.lengths_mm[1]",
            "must be positive",
        ),
        (lambda s: s.replace('kind = "robot"', 'kind = "robot"\ncolour = "red"'), "colour", "unknown key"),
        (lambda s: s.replace("a1_mm = 8.0", "a1_mm = 8.0\nwidth_mm = 3", 1), "finger.index.width_mm", "unknown key"),
        (lambda s: s.replace('kind = "robot"', 'kind = "android"'), "kind", "robot, human"),
        (
            lambda s: s.replace("base_rpy_deg = [0.0, 0.0, 0.0]", 'base_rpy_deg = [0.0, "x", 0.0]', 1),
            "finger.index.base_rpy_deg",
            "list of 3 numbers",
        ),
        (lambda s: s.replace("a1_mm = 8.0\n", "", 1), "finger.index.a1_mm", "missing"),
        (lambda s: s.replace("[[finger]]", "[finger", 1), "", "not valid TOML"),
        # entries that are not tables (issue 9): one line naming the file and the key, no traceback
        (lambda s: _head(s) + "finger = 3\n", "finger", "expected five [[finger]] tables, got the integer 3"),
        (lambda s: _head(s) + 'finger = "x"\n', "finger", "got the string 'x'"),
        (
            lambda s: _head(s) + "finger = [1, 2, 3, 4, 5]\n",
            "finger[0]",
            "expected a [[finger]] table, got the integer 1",
        ),
        (lambda s: _head(s) + "[finger]\nindex = 3\n", "finger", "got one [finger] table"),
        (lambda s: s.replace("[[finger]]", '[[finger]]\nname = "thumb"\n[[fingerz]]', 1), "fingerz", "unknown key"),
        (lambda s: _head(s) + "[fingers]\nindex = 3\n", "fingers", "unknown key"),
        (lambda s: s.replace('name = "fps_hand"', "name = 3", 1), "name", "expected a string, got the integer 3"),
        (lambda s: s.replace("a1_mm = 8.0", "a1_mm = true", 1), "finger.index.a1_mm", "got the boolean True"),
        (lambda s: s.replace("[-36.0, 31.0]", "[-36.0, nan]", 1), "finger.thumb.limits_deg", "values must be finite"),
    ],
)
def test_bad_model_file_names_file_and_key(tmp_path, edit, key, message):
    path = _write(tmp_path, edit(SOURCE))
    with pytest.raises(ModelError) as info:
        load_hand(path)
    text = str(info.value)
    assert text.startswith(str(path))
    assert key in text and re.search(re.escape(message), text), text


def test_unknown_model_name_lists_the_available_ones():
    with pytest.raises(ModelError, match=r"available: .*fps_hand"):
        load_hand("allegro_hand")


def test_the_paper_s_hand_also_loads_by_its_old_name():
    """fps_hand (the Feature Points Set paper's 20-DOF hand) was called seed_robot: command lines and files that
    name it so still work, as the same model."""
    from app.hands.profile import load_robot

    for old, new in (("seed_robot", "fps_hand"), ("seed_robot_left", "fps_hand_left")):
        for model in (load_hand(old), load_robot(old)):
            assert isinstance(model, type(load_hand(new))) and model.name == new
            np.testing.assert_array_equal(model.limits, load_hand(new).limits)
    assert "seed_robot" not in available_models()  # listed by today's name only
