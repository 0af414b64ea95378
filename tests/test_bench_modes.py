"""Every `handmap bench` mode runs as the README runs it and writes its figures to --json.

Tiny sizes, the real components (MuJoCo, mapper processes over Zenoh, the dashboard in headless
Chromium); the assertions are about the fields and their plausible ranges, never about how fast
this machine is: the figures themselves are what the command prints. (--latency and --soak are
tested in test_bench_latency.py, --weights in test_weights.py, the timing of the mapping and of
--robot in test_bench_mapping.py.)
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from cli_util import script
from deadlines import COLD_START_S, deadline_s

from app.bench.mapping import VARIANTS
from app.trajectory import joint_columns, write_trajectory

pytestmark = pytest.mark.process


def bench(tmp_path: Path, *args: str, timeout: float = 300.0) -> dict:
    """`handmap bench ARGS --json FILE` in tmp_path; its JSON, with the machine it names."""
    out = tmp_path / "bench.json"
    run = subprocess.run(
        [script("handmap"), "bench", *args, "--json", str(out)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=deadline_s(timeout),
    )
    assert run.returncode == 0, run.stdout + run.stderr
    result = json.loads(out.read_text())
    assert result["machine"]["cores"] >= 1 and result["machine"]["versions"]["mujoco"], result["machine"]
    return result


@pytest.mark.slow
def test_sim_seconds_times_the_simulated_hand_with_and_without_its_limits(tmp_path: Path, human) -> None:
    """The default mode on a 12-frame trajectory (every optimizer), then 0.5 s of MuJoCo."""
    theta = np.random.default_rng(5).uniform(human.limits[:, 0], human.limits[:, 1], size=(12, 20))
    write_trajectory(tmp_path / "motion.csv", np.arange(12) / 30.0, joint_columns(theta))
    result = bench(tmp_path, "--trajectory", "motion.csv", "--cycles", "20", "--sim-seconds", "0.5")
    mapping = result["mapping"]
    assert mapping["frames"] == 12 and list(mapping["optimizers"]) == [name for name, _ in VARIANTS]
    for name, s in mapping["optimizers"].items():
        assert s["cycles"] >= 12 and 0 < s["median_us"] <= s["p99_us"] <= s["max_us"], name
        if dict(VARIANTS)[name].collision_weight == 0:  # the collision term trades D for fingers kept apart
            assert 0 <= s["mean_D"] <= s["mean_D_k1"] + 1e-12, name
    sim = result["simulation"]
    assert sim["model"] == "fps_hand" and sim["steps"] > 0 and 0 < sim["timestep"] < 0.01
    assert sim["sim_s"] == pytest.approx(sim["steps"] * sim["timestep"])
    assert 0 < sim["wall_s"] <= 0.5 + 1.0 and sim["steps_per_s"] > 0 and sim["realtime_factor"] > 0
    assert 0 <= sim["mean_contacts"] <= sim["max_contacts"] and 0 <= sim["limited_fraction"] <= 1
    assert sim["limits_cost"] > 0 and sim["limited_steps_per_s"] > 0


def test_ros2_measures_the_codecs_and_both_paths(tmp_path: Path) -> None:
    result = bench(tmp_path, "--ros2", "--ros2-samples", "8")["ros2"]
    assert result["config"]["samples"] == 8
    assert result["codec"]["json_us"] > 0 and result["codec"]["cdr_us"] > 0
    for path in ("json_path", "ros2_path"):
        figures = result[path]
        assert (figures["samples"], figures["lost"], figures["rejected"]) == (8, 0, 0), figures
        assert 0 < figures["median_us"] <= figures["p99_us"] <= figures["max_us"], figures


@pytest.mark.slow
def test_startup_times_a_cold_and_a_warm_demo(tmp_path: Path) -> None:
    """A cold start compiles the kernels into a fresh cache folder; the warm one loads them."""
    timeout = deadline_s(COLD_START_S)
    result = bench(tmp_path, "--startup", "--startup-timeout", str(timeout), timeout=3 * COLD_START_S)["startup"]
    runs = result["runs"]
    assert [(run["kind"], run["repeat"]) for run in runs] == [("cold", 0), ("warm", 0)]
    for run in runs:
        assert run["http_s"] is not None and 0 < run["http_s"] < timeout, run
        assert run["command_s"] is not None and 0 < run["command_s"] < timeout, run
        assert set(run["phases"]) <= {"compiling", "normalization", "waiting", "mapping"} and run["phases"], run
        assert Path(run["log"]).is_file()


DASHBOARD_ARGS = ("--dashboard-seconds", "2", "--dashboard-repeats", "1", "--dashboard-clients", "1")


@pytest.mark.slow
@pytest.mark.browser
def test_dashboard_compares_the_mapper_without_and_with_the_page(tmp_path: Path) -> None:
    pytest.importorskip("playwright.sync_api")
    result = bench(tmp_path, "--dashboard", *DASHBOARD_ARGS, timeout=2 * COLD_START_S)
    for setting in ("as_launched", "remote_like"):
        figures = result[setting]
        assert [phase["dashboard"] for phase in figures["phases"]] == [False, True], setting
        assert figures["mapper_p99_us_without"] > 0 and figures["mapper_p99_us_with"] > 0
        assert figures["p99_ratio"] == pytest.approx(figures["mapper_p99_us_with"] / figures["mapper_p99_us_without"])
        assert figures["tick_ms_median"] > 0 and figures["scene_update_hz"] >= 0  # (none in 2 s on a loaded day)
        assert len(figures["client_frames_per_s"]) == 1 and figures["client_frames_per_s"][0] >= 0
        for phase in figures["phases"]:
            assert phase["seconds"] >= 2 and phase["mapper"]["n"] > 0 and phase["rss_mb_end"] > 0, phase
    assert result["remote_like"]["browser_nice"] == 19 and result["as_launched"]["browser_nice"] is None


@pytest.mark.slow
@pytest.mark.browser
def test_two_hands_times_the_dashboard_tick_with_one_hand_and_with_two(tmp_path: Path) -> None:
    pytest.importorskip("playwright.sync_api")
    result = bench(tmp_path, "--two-hands", *DASHBOARD_ARGS, timeout=2 * COLD_START_S)["two_hands"]
    assert [phase["hands"] for phase in result["phases"]] == [1, 2]
    for hands in ("one_hand", "two_hands"):
        figures = result[hands]
        assert 0 < figures["tick_ms_median"] <= figures["tick_ms_p99"] and figures["scene_update_hz"] >= 0, figures
    assert all(phase["clients"] == 1 for phase in result["phases"])


def test_flood_measures_the_flooded_mapper_s_memory_and_it_survives(tmp_path: Path) -> None:
    """--flood with two peers of 50 messages of 10 kB: one RSS figure before and one after each flood."""
    result = bench(tmp_path, "--flood", "--floods", "2", "--flood-count", "50", "--flood-size", "10000")["flood"]
    assert {k: result["config"][k] for k in ("target", "floods", "count", "size_bytes")} == {
        "target": "mapper",
        "floods": 2,
        "count": 50,
        "size_bytes": 10000,
    }
    assert len(result["rss_mb"]) == 3 and all(x > 10 for x in result["rss_mb"]), result
    assert result["growth_mb"] == pytest.approx(result["rss_mb"][-1] - result["rss_mb"][0], abs=0.11)
    assert result["alive"] is True and result["seconds"] > 0


@pytest.mark.slow
@pytest.mark.browser
def test_xr_times_the_headset_path_by_stage_next_to_a_glove(tmp_path: Path) -> None:
    result = bench(tmp_path, "--xr", "--xr-seconds", "2", timeout=2 * COLD_START_S)["xr"]
    xr, glove = result["xr"], result["glove"]
    assert xr["frame_rate_hz"] > 0 and glove["rate_hz"] == pytest.approx(max(xr["frame_rate_hz"], 1.0))
    stages = [xr[k] for k in ("page_to_glove", "glove_to_command", "page_to_command")]
    assert all(s["n"] == stages[0]["n"] > 0 and s["median_us"] > 0 for s in stages), stages
    assert xr["page_to_command"]["mean_us"] == pytest.approx(
        xr["page_to_glove"]["mean_us"] + xr["glove_to_command"]["mean_us"], rel=1e-6
    )  # the stages add up, command by command
    assert glove["glove_to_command"]["n"] > 0 and glove["glove_to_command"]["median_us"] > 0
