"""Robot profiles: the shipped ones load; a bad profile is refused with the file and the key named."""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from app.errors import ModelError
from app.hands.model import MODELS_DIR
from app.hands.profile import PROFILE_FILE, ROBOTS_ENV, load_profile, parse_profile
from app.joints import joint_index

SEED = MODELS_DIR / "fps_hand" / PROFILE_FILE


def seed_data() -> dict[str, Any]:
    return tomllib.loads(SEED.read_text())


def test_seed_profile_drives_each_canonical_joint_of_its_urdf() -> None:
    profile = load_profile("fps_hand")
    assert profile.present.all() and profile.hold == {}
    S = profile.source_matrix()
    assert S.shape == (20, 20)
    np.testing.assert_array_equal(S, np.eye(20))
    assert profile.joints["ring_pip"].finger == "ring"
    assert profile.joints["ring_pip"].k_bounds == (0.5, 1.5)


_DELETE = object()


def _set(path: str, value: Any = _DELETE) -> Callable[[dict[str, Any]], None]:
    """An edit of the parsed TOML at a slash-separated path (list items by number); no value deletes."""

    def edit(data: dict[str, Any]) -> None:
        *parents, last = (int(p) if p.isdigit() else p for p in path.split("/"))
        node: Any = data
        for part in parents:
            node = node[part]
        if value is _DELETE:
            del node[last]
        else:
            node[last] = value

    return edit


BAD = [
    (_set("colour", "red"), "colour: unknown key; valid keys:"),
    (_set("urdf", "nowhere.urdf"), "urdf: 'nowhere.urdf' not found; looked in"),
    (_set("palm_link", "wrist"), "palm_link: no link 'wrist'"),
    (_set("side", "up"), "side: 'up' is not one of left, right"),
    (_set("palm_rpy_deg", [0, 0]), "palm_rpy_deg: expected 3 finite numbers"),
    (_set("command_order", ["index_mcp"]), "command_order: every movable, non-mimic URDF joint must be listed"),
    (_set("command_order", ["index_mcp", "index_mcp"]), "command_order: 'index_mcp' is listed twice"),
    (_set("command_order", ["index_tip_joint"]), "command_order: 'index_tip_joint' is not a movable URDF joint"),
    (_set("finger/ring"), "finger: expected one entry per finger"),
    (_set("finger/ring", "missing"), "finger.ring: expected a table"),
    (_set("finger/ring/chain", "index_tip"), "finger.ring.points[0]: 'ring_knuckle' is not a link of the chain"),
    (_set("finger/ring/chain", "palm"), "finger.ring.chain: 'palm' is not a link below palm_link"),
    (_set("finger/ring/points", ["ring_tip"]), "finger.ring.points: expected 5 points"),
    (
        _set("finger/ring/points/2", {"between": ["ring_medial", "ring_distal"], "fraction": 1.5}),
        "finger.ring.points[2]: fraction: expected a number in [0, 1]",
    ),
    (_set("joint/ring_pip/source", {"ring_pp": 1.0}), "joint.ring_pip.source.ring_pp: unknown human joint; valid:"),
    (_set("joint/ring_pip/source", {"ring_pip": 0}), "joint.ring_pip.source.ring_pip: expected a nonzero"),
    (_set("joint/ring_pip/k_bounds", [1.5, 0.5]), "joint.ring_pip.k_bounds: expected [lo, hi] with lo < hi"),
    (_set("joint/ring_pip/gain", 2.0), "joint.ring_pip.gain: unknown key"),
    (_set("joint/ring_pip"), "joint.ring_pip: missing: drive it"),
    (_set("hold_deg", {"ring_pip": 10.0}), "joint.ring_pip: also held in hold_deg.ring_pip"),
    (_set("hold_deg", {"wrist": 10.0}), "hold_deg.wrist: not a command joint"),
    (_set("finger/ring", "absent"), "joint.ring_abd: no finger chain passes through it"),
    (_set("finger/thumb/points/4", "UNDECIDED: no tip link"), "finger.thumb.points[4]: left undecided by the importer"),
]


@pytest.mark.parametrize(("edit", "message"), BAD, ids=[m.split(":")[0] for _, m in BAD])
def test_bad_profile_is_refused_naming_the_file_and_the_key(edit: Any, message: str) -> None:
    data = copy.deepcopy(seed_data())
    edit(data)
    with pytest.raises(ModelError) as error:
        parse_profile(data, SEED)
    assert str(error.value).startswith(f"{SEED}: ")
    assert message in str(error.value)


def test_a_held_joint_and_a_point_between_two_links_are_accepted() -> None:
    data = seed_data()
    del data["joint"]["little_dip"]
    data["hold_deg"] = {"little_dip": 30.0}
    data["finger"]["little"]["points"][3] = {"between": ["little_medial", "little_tip"], "fraction": 0.25}
    profile = parse_profile(data, SEED)
    assert profile.hold == {"little_dip": pytest.approx(np.radians(30.0))}
    assert profile.source_matrix()[profile.command_index("little_dip")].sum() == 0
    assert profile.fingers[4] is not None and profile.fingers[4].points[3].fraction == 0.25
    assert profile.source_matrix()[profile.command_index("index_mcp"), joint_index("index_mcp")] == 1.0


def test_urdf_is_found_through_the_search_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    elsewhere = tmp_path / "robots" / "seed"
    elsewhere.mkdir(parents=True)
    (elsewhere / "seed.urdf").write_bytes((MODELS_DIR / "fps_hand" / "fps_hand.urdf").read_bytes())
    data = seed_data()
    data["urdf"] = "seed/seed.urdf"
    profile_path = tmp_path / "mine" / PROFILE_FILE
    with pytest.raises(ModelError, match=f"add the folder holding it to \\${ROBOTS_ENV}"):
        parse_profile(data, profile_path)
    monkeypatch.setenv(ROBOTS_ENV, f"{tmp_path / 'empty'}:{tmp_path / 'robots'}")
    assert parse_profile(data, profile_path).tree.path == (elsewhere / "seed.urdf").resolve()


def test_shared_robots_are_found_from_the_current_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    shared = tmp_path / "shared" / "robots" / "seed"  # a checkout in tmp_path/handmap beside ../shared
    shared.mkdir(parents=True)
    (shared / "seed.urdf").write_bytes((MODELS_DIR / "fps_hand" / "fps_hand.urdf").read_bytes())
    (tmp_path / "handmap").mkdir()
    monkeypatch.chdir(tmp_path / "handmap")
    monkeypatch.delenv(ROBOTS_ENV, raising=False)
    data = seed_data()
    data["urdf"] = "seed/seed.urdf"
    assert parse_profile(data, tmp_path / "mine" / PROFILE_FILE).tree.path == (shared / "seed.urdf").resolve()


def test_unknown_profile_names_the_available_ones() -> None:
    with pytest.raises(ModelError, match=r"no robot profile 'nope'.*available: .*fps_hand"):
        load_profile("nope")
