"""The latency and soak benchmarks produce sane figures (short runs; the real ones take minutes).

Real processes over real Zenoh on loopback; the assertions are about counts, orderings and sizes,
not about how fast this (shared) machine is: the timing figures are what `handmap bench --latency`
prints.
"""

from __future__ import annotations

import json
import math

import pytest

from app.bench.latency import LatencyConfig, format_latency, latency_benchmark
from app.bench.soak import SoakConfig, format_soak, soak_benchmark

pytestmark = [pytest.mark.process, pytest.mark.slow]  # the latency fixture alone takes over a minute

WARMUP_S = 0.1  # the benchmark leaves out the first WARMUP_S * rate seqs of each run


def sane(stats: dict, at_most: int) -> None:
    assert 0 < stats["n"] <= at_most, stats
    assert 0 < stats["median_us"] <= stats["p99_us"] <= stats["max_us"], stats


@pytest.fixture(scope="module")
def latency() -> dict:
    return latency_benchmark(LatencyConfig(rates_hz=(1000.0,), seconds=1.0, warmup_s=WARMUP_S))


def test_latency_figures_are_sane(latency: dict) -> None:
    json.dumps(latency, allow_nan=False)  # strict JSON
    runs = {(r["rate_hz"], r["path"]): r for r in latency["runs"]}
    assert set(runs) == {(1000.0, "raw"), (1000.0, "pipeline")}
    for (rate, path), r in runs.items():
        assert r["published"] <= rate * (WARMUP_S + 1.0) + 1  # the glove is never ahead of its rate
        assert r["counted"] == r["published"] - math.ceil(WARMUP_S * rate)  # the warm-up is not counted
        sane(r["one_way"], r["counted"])
        out = r["relay"] if path == "raw" else r["pipeline"]
        sane(out, r["counted"])
        assert out["duplicates"] == 0 and 0 <= out["lost"] <= r["counted"]
        assert out["n"] + out["lost"] == r["counted"]  # every counted sample arrived once or is lost
    for rate in (1000.0,):
        raw, pipe = runs[(rate, "raw")], runs[(rate, "pipeline")]
        assert raw["bytes"]["out"] == pytest.approx(raw["bytes"]["glove"] + 40, abs=2)  # the relay's padding
        assert abs(raw["bytes"]["out"] - pipe["bytes"]["out"]) < 0.1 * pipe["bytes"]["out"]  # same sizes
        stages = pipe["stages"]
        for name in ("glove_to_mapper", "hand_over", "mapper_to_sink"):
            assert stages[name]["n"] == pipe["pipeline"]["n"] and stages[name]["median_us"] > 0
        assert (
            0 < stages["map"]["median_us"] <= stages["map"]["p99_us"]
            and 0 < stages["map"]["n"] <= pipe["pipeline"]["n"]
        )
        assert stages["glove_to_mapper"]["median_us"] < pipe["pipeline"]["median_us"]
        counters = pipe["pipeline"]["mapper"]
        assert counters["rejected"] == 0 and counters["received"] >= pipe["counted"] - pipe["pipeline"]["lost"]
        assert counters["taken"] + counters["dropped"] == counters["received"]
        commands = pipe["pipeline"]["commands"]
        assert commands["published"] == counters["taken"] and commands["lost"] == 0  # commands go with BLOCK
    assert [s["rate_hz"] for s in latency["summary"]] == [1000.0]
    for s in latency["summary"]:
        assert math.isclose(s["budget_p99_us"], 2 * s["relay_p99_us"] + s["map_p99_us"])
        assert isinstance(s["met"], bool)


def test_latency_table_names_every_rate_and_path(latency: dict) -> None:
    table = format_latency(latency)
    for text in ("1000 Hz", "raw one-way (1 hop)", "raw relay (2 hops)", "pipeline (2 hops+map)",
                 "stages p50/p99", "target"):  # fmt: skip
        assert text in table, table


def test_soak_samples_the_mappers_memory() -> None:
    result = soak_benchmark(SoakConfig(seconds=2.0, rate_hz=500.0, sample_every_s=0.1, warmup_fraction=0.25))
    json.dumps(result, allow_nan=False)
    assert result["mapper_alive"] and 0 < result["published"] <= 500 * 2.0 + 1
    assert 0 < result["commands"] <= result["published"] and result["out_of_order"] == 0
    assert len(result["rss_mb"]) >= 2 and all(50 < mb < 4000 for _, mb in result["rss_mb"])
    assert [t for t, _ in result["rss_mb"]] == sorted(t for t, _ in result["rss_mb"])
    assert result["rss_judged_start_mb"] <= result["rss_max_mb"]
    assert "mapper RSS" in format_soak(result)
