"""Both hands at once: a left and a right hand on one demo stack (a mapper process, a glove and a MuJoCo
robot per hand, one Zenoh session, one dashboard) in a real headless Chromium; `--hands` on the
command line (its errors, the models per side, the demo motions of two hands); `handmap mapper
--hands left,right` as a process answering on both hands' keys.

The stack is light, as test_dashboard_lock.py's (a 30 Hz glove, slow scene and plot updates): two
software-WebGL hand pairs on a loaded 2-core machine. Every wait polls with deadlines.py. The stack's
tests skip, saying so, where the Allegro URDF is not on this machine (no ../shared/robots and no
$HANDMAP_ROBOTS).
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Iterator

import numpy as np
import pytest
from cli_util import running, script, stop_with_sigterm
from dashboard_util import PAGE_TIMEOUT_S, demo_stack, fair_browsers, lower_bound_thumb, observer_of, pump
from deadlines import ANSWER_S, COLD_START_S, deadline_s, wait_until
from node_util import recording
from zenoh_util import endpoint, free_port, session, session_pair

from app.cli import build_parser, main
from app.commands.dashboard_options import stack_config_from_args
from app.commands.demo import with_demo_nodes
from app.commands.robot import driver_options
from app.dashboard.app import DashboardConfig
from app.dashboard.controls import global_bounds
from app.dashboard.server import ServerConfig
from app.glove.motions import make_motion
from app.glove.node import GloveConfig, GloveError, GloveNode
from app.hands.profile import load_robot, robot_joint_names
from app.joints import JOINT_NAMES
from app.mapping.node import MapperNodeConfig
from app.mapping.remote import RemoteMapper
from app.robot.node import RobotNodeConfig
from app.stack import HandNodes, Stack
from app.transport.keys import Keys
from app.transport.query import ask
from app.transport.session import Session, SessionConfig, TransportError, free_tcp_port
from tests.test_chain import _profile

SIDES = ("left", "right")
# the right robot a profile (named joints in its commands), the left one the paper's D-H hand (the canonical 20)
MODELS = {"left": ("human_default_left", "fps_hand_left"), "right": ("human_default", "allegro_hand")}


def two_hands() -> tuple[HandNodes, ...]:
    """Both hands' nodes with MODELS: the demo glove (30 Hz) and the MuJoCo robot."""
    return tuple(
        HandNodes(
            Keys(hand=side),
            MapperNodeConfig(human=MODELS[side][0], robot=MODELS[side][1], engaged=True, disengage_after_s=None),
            GloveConfig(motion="pinch_power", rate_hz=30.0, human=MODELS[side][0]),
            RobotNodeConfig(robot=MODELS[side][1], state_rate_hz=50.0),
        )
        for side in ("right", "left")  # given right first: the dashboard still shows the left hand first
    )


@pytest.fixture(scope="module")
def stack(tmp_path_factory) -> Iterator[Stack]:
    _profile(MODELS["right"][1])  # skips, saying so, where its URDF is not on this machine
    dashboard = DashboardConfig(
        server=ServerConfig(port=free_tcp_port()),
        scene_rate_hz=10.0, trail_rate_hz=5.0, plot_rate_hz=1.0, status_rate_hz=1.0,
        recordings=tmp_path_factory.mktemp("recordings"),
    )  # fmt: skip
    with demo_stack(dashboard, hands=two_hands()) as s:
        assert wait_until(lambda: all(h.mapper.last_cycle() is not None for h in s.hands), timeout=COLD_START_S), (
            "a hand's mapper maps no glove samples"
        )
        yield s


@pytest.fixture(scope="module")
def observer(stack: Stack) -> Iterator[Session]:
    with observer_of(stack) as s:
        yield s


@pytest.fixture(scope="module")
def page(stack: Stack, browser):
    from browser import open_dashboard

    assert stack.dashboard is not None
    fair_browsers()
    c = open_dashboard(browser, stack.dashboard.url, timeout_s=PAGE_TIMEOUT_S, viewport={"width": 1300, "height": 700})
    yield c
    c.close()


def mapper_of(stack: Stack, side: str) -> RemoteMapper:
    """One hand's mapper as the stack sees it."""
    mapper = next(h.mapper for h in stack.hands if h.keys.hand == side)
    assert mapper is not None
    return mapper


def config_of(observer: Session, side: str) -> dict:
    """One hand's mapper configuration as an external node reads it (its mapper/config queryable)."""
    ok, body = ask(observer, Keys(hand=side).mapper_config, timeout=deadline_s(ANSWER_S))
    assert ok, body
    return json.loads(body)


# ------------------------------------------------------------------------------ the page


@pytest.mark.process
def test_the_page_shows_two_hand_pairs_and_two_sets_of_plots_and_commands_flow_on_both_hands(stack, page, observer):
    dashboard = stack.dashboard
    assert [h.keys.hand for h in dashboard.hands] == ["left", "right"]  # the left hand's pair first, on the left
    left, right = (h.scene.human_hand.root.position[0] for h in dashboard.hands)
    assert left < right
    # the scene: each pair's human, commanded and measured robot meshes under its side
    parts = [f"/{side}/{part}/" for side in SIDES for part in ("human", "robot", "robot_measured")]
    for part in parts:
        assert pump(page.page, lambda part=part: any(n.startswith(part) for n in page.mesh_names())), part
    assert not any(n.startswith(("/human/", "/robot/")) for n in page.mesh_names())  # no pair outside a side
    # both pairs get the width: the plots panel starts minimized to its tabs at the left edge
    view = page.page.locator("canvas").first.bounding_box()
    assert view is not None and view["width"] >= 0.5 * 1300, view  # (docked open, the plots left 0.4 of it)
    # the plots: one tab per hand (a click opens the panel), each with its own plots
    for side in SIDES:
        page.page.get_by_role("tab", name=f"Plots: {side} hand").click()
        assert pump(page.page, lambda: page.page.get_by_text("Generalized Distance D vs D(k=1)").count() >= 1)
    assert all(h.plots.distance is not None for h in dashboard.hands)
    assert dashboard.hands[0].plots.distance is not dashboard.hands[1].plots.distance
    assert page.page.get_by_text("Status: left hand").count() == 1
    assert page.page.get_by_text("Status: right hand").count() == 1
    # commands on both hands' keys, each with its own robot's joints, seq increasing
    keys = {side: Keys(hand=side).robot_command for side in SIDES}
    with recording(observer, *keys.values()) as rec:
        assert wait_until(lambda: all(rec.count(k) >= 10 for k in keys.values()), timeout=60.0)
    for side, key in keys.items():  # the recording has stopped: counts and messages are one snapshot
        names = robot_joint_names(load_robot(MODELS[side][1]))
        assert tuple(mapper_of(stack, side).robot_joints) == names
        assert len(rec.joints(key, names=names)) >= 10  # every command decodes for these joints (or this raises)
        messages = rec.objects(key)
        assert all(tuple(m.get("name", JOINT_NAMES)) == names for m in messages), side
        seqs = [m["seq"] for m in messages]
        assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs), (side, seqs)


@pytest.mark.process
def test_a_setting_in_one_hand_s_controls_reaches_only_that_hand_s_mapper(stack, page, observer):
    before = {side: config_of(observer, side) for side in SIDES}
    assert before["left"]["lo"] == [0.5] * 20
    right_lo = global_bounds(mapper_of(stack, "right").mapper_config)[0]  # the Allegro hand's own k bounds
    thumbs = lower_bound_thumb(page.page)
    assert pump(page.page, lambda: thumbs.count() == 2)  # one per hand, the left hand's folder first
    assert page.page.get_by_text("Left hand").count() >= 1 and page.page.get_by_text("Right hand").count() >= 1
    try:
        thumbs.nth(0).focus()
        thumbs.nth(0).press("ArrowRight")  # 0.5 -> 0.55
        assert pump(page.page, lambda: config_of(observer, "left")["lo"] == pytest.approx([0.55] * 20))
        page.page.wait_for_timeout(1000)  # room for a wrong change to travel, had one been made
        assert config_of(observer, "right") == before["right"]
        assert mapper_of(stack, "right").mapper_config.lo == tuple(before["right"]["lo"])
        assert pump(page.page, lambda: thumbs.nth(1).get_attribute("aria-valuenow") == f"{right_lo:g}")
    finally:
        mapper_of(stack, "left").update_config({"lo": 0.5})


# ------------------------------------------------------------------------------ the command line


def parsed(*argv: str) -> argparse.Namespace:
    return build_parser().parse_args(list(argv))


@pytest.mark.process
@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["demo", "--hands", "left,left"], "left given twice: each side once"),
        (["serve", "--hands", "left,middle"], "'middle' is not a side; expected sides from left, right"),
        (["mapper", "--hands", ""], "'' is not a side"),
        (["demo", "--hand", "left", "--hands", "left,right"], "give --hand for one hand or --hands for several"),
        (["demo", "--hands", "left,right", "--robot", "shadow_hand"], "--robot left=NAME --robot right=NAME"),
        (["serve", "--hands", "right,left", "--robot", "middle=x"], "SIDE=NAME with a side from left, right"),
        (["mapper", "--hand", "right", "--robot", "left=fps_hand_left"], "no left hand runs here"),
        (["demo", "--hands", "left,right", "--robot", "left=fps_hand"], "use --robot fps_hand_left"),
        (["mapper", "--hands", "left,right", "--human", "right=human_default_left"], "use --human human_default"),
    ],
)
def test_hands_errors_name_what_would_work(argv, expected, capsys):
    """Each refused before a page or a mapper runs, in one line, without a traceback."""
    extra = ["--listen", endpoint(free_port())] + (["--port", str(free_port())] if argv[0] != "mapper" else [])
    assert main([*argv, *extra]) == 2
    err = capsys.readouterr().err
    assert expected in err and "Traceback" not in err, err


def test_each_side_gets_its_defaults_or_the_model_named_for_it():
    config = stack_config_from_args(parsed("serve", "--hands", "right,left", "--robot", "right=allegro_hand"), False)
    assert [(h.keys.hand, h.mapper.human, h.mapper.robot) for h in config.hands] == [
        ("right", "human_default", "allegro_hand"),
        ("left", "human_default_left", "fps_hand_left"),
    ]
    one = stack_config_from_args(parsed("serve", "--hand", "left"), False)  # one hand: as before --hands
    assert (one.hands, one.keys.hand, one.mapper.robot) == ((), "left", "fps_hand_left")
    assert stack_config_from_args(parsed("serve"), False).keys.hand == "right"


@pytest.mark.parametrize("motion", ["pinch_power", "wave", "random"])
def test_mirrored_gloves_play_the_same_angles_and_independent_ones_differ(motion):
    def gloves(mode: str) -> dict[str, GloveConfig]:
        args = parsed("demo", "--hands", "left,right", "--motion", motion, "--seed", "3", "--hands-motion", mode)
        config = stack_config_from_args(args, False)
        driver = driver_options(args, len(config.hands))
        nodes = [with_demo_nodes(args, hand, None, mode == "independent", driver) for hand in config.hands]
        assert [(n.robot.robot, n.robot.keys.hand) for n in nodes if n.robot] == [
            ("fps_hand_left", "left"),
            ("fps_hand", "right"),
        ]
        return {n.keys.hand: n.glove for n in nodes if n.glove is not None}

    def angles(glove: GloveConfig, t: np.ndarray) -> np.ndarray:
        source = glove.source()
        return np.array([source.at(glove.start_s + ti) for ti in t])

    t = np.linspace(0.0, 10.0, 41)
    mirrored, independent = gloves("mirrored"), gloves("independent")
    assert mirrored["left"].human == "human_default_left" and mirrored["right"].human == "human_default"
    np.testing.assert_array_equal(angles(mirrored["left"], t), angles(mirrored["right"], t))
    assert independent["right"] == mirrored["right"]  # the right glove plays as it does alone
    assert independent["left"].seed == 4
    period = make_motion(motion).period
    assert independent["left"].start_s == (0.0 if period is None else period / 2)
    assert np.max(np.abs(angles(independent["left"], t) - angles(independent["right"], t))) > np.radians(10)


def test_a_glove_started_later_in_its_motion_plays_from_there_over_zenoh():
    """start_s (the independent left glove's phase): the first message is the motion at start_s."""
    config = GloveConfig(motion="pinch_power", rate_hz=50.0, start_s=3.6, keys=Keys(hand="right"))
    with session_pair() as (a, b, _), recording(b, config.keys.glove_joints) as rec:
        started = time.time()
        with GloveNode(config, a):
            assert wait_until(lambda: rec.count(config.keys.glove_joints) >= 3, timeout=30.0)
        first = rec.joints(config.keys.glove_joints)[0]
        received = rec.raw(config.keys.glove_joints)[0][0]
    # source time runs with the wall clock from start_s: never before it, never ahead of the time since start
    assert 3.6 <= first.extra["t_source"] <= 3.6 + (received - started)
    np.testing.assert_allclose(first.position, config.source().at(first.extra["t_source"]), atol=1e-9)
    with pytest.raises(GloveError, match="start_s -1"):
        GloveConfig(start_s=-1.0)


# ------------------------------------------------------------------------------ handmap mapper --hands


@pytest.mark.process
def test_handmap_mapper_with_two_hands_answers_on_both_config_queryables(tmp_path):
    zenoh = endpoint(free_port())
    args = [script("handmap"), "mapper", "--hands", "left,right", "--listen", zenoh, "--eps", "0.02"]
    with running(args, tmp_path) as (proc, lines), session(SessionConfig(connect=(zenoh,))) as observer:

        def answered(side: str) -> dict | None:
            """The side's configuration, None while its queryable does not answer (the process starting)."""
            try:
                ok, body = ask(observer, Keys(hand=side).mapper_config, timeout=deadline_s(2.0))
            except TransportError:
                return None
            return json.loads(body) if ok else None

        for side in SIDES:
            assert wait_until(lambda side=side: answered(side) is not None, timeout=COLD_START_S), "".join(lines[-30:])
            assert answered(side)["eps"] == 0.02
        stop_with_sigterm(proc, lines)
    assert not any("Traceback" in line for line in lines)
