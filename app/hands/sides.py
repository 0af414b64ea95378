"""Left and right hands: each side's default models, and the rule that pairs a glove with its models.

A node's hand id in the keys is its side: `handmap/left/glove/joints` carries a left hand's angles.
The 20 canonical joint angles mean the same on both sides (a positive abduction moves a finger
towards the little finger, a negative flexion closes it), so demo motions, recordings and mapper
settings serve either hand, and a left pair maps exactly as its right twin does (the same k, D and
commands). What must match are the models: the glove's human model is of the glove's side, and so
is the robot it drives. A left glove on a right robot (or the reverse) is refused with an error
naming the model that would match, unless mirroring is asked for (`allow_mirror`): then the mapper
maps with the human model's mirror image, and the robot makes the mirror image of the operator's
hand. A robot given as an MJCF file has no side and is not checked.
"""

from __future__ import annotations

from app.errors import ConfigError, ModelError
from app.hands.model import SIDES, HandModel, available_models, load_hand, mirror_files, mirrored, read_toml
from app.hands.profile import PROFILE_FILE, RobotProfile, available_profiles, load_robot, model_folder

DEFAULT_HUMAN = {"right": "human_default", "left": "human_default_left"}
DEFAULT_ROBOT = {"right": "fps_hand", "left": "fps_hand_left"}


def hand_side(hand: str) -> str:
    """The side of a node's hand id; raises ConfigError unless it is `left` or `right`."""
    if hand not in SIDES:
        raise ConfigError(f"hand {hand!r}: a node's hand id is the side of its hand, one of {', '.join(SIDES)}")
    return hand


def check_human(hand: str, human: HandModel) -> None:
    """Refuse a human model of the other side than the glove's `hand` (naming the one that matches)."""
    side = hand_side(hand)
    if human.side != side:
        raise ModelError(
            f"human model {human.name} is a {human.side} hand, and --hand {side} is a {side} glove: "
            f"use {_matching('--human', human, side)}"
        )


def check_robot(hand: str, robot: HandModel | RobotProfile, allow_mirror: bool) -> None:
    """Refuse a robot of the other side than `hand` unless allow_mirror (naming the one that matches)."""
    side = hand_side(hand)
    if robot.side != side and not allow_mirror:
        raise ModelError(
            f"robot {robot.name} is a {robot.side} hand, and --hand {side} is a {side} glove: use "
            f"{_matching('--robot', robot, side)}, or --allow-mirror to drive {robot.name} with the mirror "
            f"image of the {side} hand"
        )


def mapping_pair(
    hand: str, human: str, robot: str, allow_mirror: bool = False
) -> tuple[HandModel, HandModel | RobotProfile]:
    """(the human model to map with, the robot) for a glove of side `hand`, by name or path: both of
    the glove's side, or with allow_mirror a robot of the other side and the human model's mirror
    image; raises ModelError naming the model that would match."""
    human_model, robot_model = load_hand(human), load_robot(robot)
    check_human(hand, human_model)
    check_robot(hand, robot_model, allow_mirror)
    if robot_model.side != human_model.side:
        human_model = mirrored(human_model)
    return human_model, robot_model


def _matching(flag: str, model: HandModel | RobotProfile, side: str) -> str:
    """`--robot fps_hand_left (its mirror image)`, or where no mirror twin ships, the models of `side`."""
    mirrors = mirror_files()  # left model -> the right one it mirrors
    twins = [left for left, right in mirrors.items() if right == model.name]
    if model.name in mirrors:
        twins.append(mirrors[model.name])
    if twins:
        return f"{flag} {twins[0]} (its mirror image)"
    kind = "human" if flag == "--human" else "robot"
    names = [m.name for m in map(load_hand, available_models()) if m.kind == kind and m.side == side]
    if kind == "robot":
        profiles = [p for p in available_profiles() if p not in names and not (model_folder(p) / "hand.toml").is_file()]
        names += [p for p in profiles if read_toml(model_folder(p) / PROFILE_FILE).get("side") == side]
    return f"a {side} {kind} model ({', '.join(names) or 'none ships'}; no mirror image of {model.name} ships)"
