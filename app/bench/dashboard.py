"""Benchmark of the dashboard: scene update rate with browser clients, the mapper's p99 with and without it, memory.

Each phase runs the demo stack (robot, glove at 100 Hz, the mapper in its own process as in the
demo, and in "with" phases the dashboard) in a fresh child process (`python -m app.bench.dashboard
--phase ...`), so the phases share no threads or interpreter state; this process only drives the
headless browsers (with the test harness tests/browser.py: these benchmarks run from a checkout with
the dev extra). Phases alternate
(without, with, without, with, ...) so that a slow spell of the machine hits both alike.

A "with" phase waits until its browser clients are connected, then measures for `seconds`:
- the mapper's cycle times (`cycle_us` of its metrics, every cycle) -> median, p99, max;
- the scene update rate of the dashboard thread (updates with new data per second) and the
  websocket frames each browser received per second;
- the resident memory (VmRSS) of the child and its mapper process every second -> start, end, slope.
A "without" phase measures the same mapper cycles with no dashboard and no browser.

    handmap bench --dashboard [--dashboard-seconds 20] [--dashboard-repeats 2] [--memory-minutes 10]
    handmap bench --two-hands [--dashboard-seconds 20] [--dashboard-repeats 2] [--dashboard-clients 1]

`--two-hands` alternates "with" phases of one hand and of two (the left and the right one, each with
its mapper process, glove and robot) and compares the dashboard thread's tick time (its last 256
ticks at the end of a phase).

The browsers are measured in two settings (see `run_from_args`): as Chromium launches itself, and
niced to 19 on one CPU, standing for clients on the operators' own machines.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import json
import logging
import os
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from types import ModuleType
from typing import Any

import numpy as np
import psutil

from app.bench.stats import percentiles_us, write_json
from app.errors import HandmapError
from app.paths import INSTALLED, PACKAGE

log = logging.getLogger("app.bench.dashboard")

MAX_CYCLE_HZ = 200  # room for the mapper's cycles per second (the demo glove sends 100 Hz)
READY = "BENCH_URL "
RESULT = "BENCH_RESULT "


def rss_mb(pid: int | None = None) -> float:
    """Resident memory of a process (default: this one) [MB]; NaN when it is gone."""
    try:
        return psutil.Process(pid).memory_info().rss / 2**20
    except psutil.Error:
        return float("nan")


def run_phase(
    with_dashboard: bool, seconds: float, clients: int, warmup_s: float, client_timeout_s: float, hands: int = 1
) -> dict:
    """One phase in this process (the child): start the stack (one hand, or with hands=2 the left and
    the right one, each with its mapper process, glove and robot), wait for clients, measure, stop.
    The mapper figures are the first hand's."""
    from app.dashboard.app import DashboardConfig
    from app.dashboard.server import ServerConfig
    from app.glove.node import GloveConfig
    from app.hands.sides import DEFAULT_HUMAN, DEFAULT_ROBOT
    from app.mapping.node import MapperNodeConfig
    from app.robot.node import RobotNodeConfig
    from app.stack import HandNodes, Stack, StackConfig
    from app.transport.keys import Keys
    from app.transport.session import SessionConfig, free_tcp_port

    both = tuple(
        HandNodes(
            Keys(hand=side),
            MapperNodeConfig(engaged=True, human=DEFAULT_HUMAN[side], robot=DEFAULT_ROBOT[side]),
            GloveConfig(human=DEFAULT_HUMAN[side]),
            RobotNodeConfig(robot=DEFAULT_ROBOT[side]),
        )
        for side in ("left", "right")
    )
    config = StackConfig(
        session=SessionConfig(listen=(f"tcp/127.0.0.1:{free_tcp_port()}",)),
        dashboard=DashboardConfig(server=ServerConfig(port=free_tcp_port())) if with_dashboard else None,
        hands=both if hands == 2 else (),
    )
    # Filled in place, touched up front: the bench's own records must not show as memory growth.
    cycle_s = np.full(int(seconds * MAX_CYCLE_HZ) + 1000, np.nan)  # mapper cycle times [s]
    memory = np.full((int(seconds) + 3, 3), np.nan)  # (t [s], RSS of this process, of the mapper [MB])
    n_cycles = 0
    recording = threading.Event()

    def on_cycle(cycle: Any) -> None:
        nonlocal n_cycles
        if recording.is_set() and n_cycles < len(cycle_s):
            cycle_s[n_cycles] = cycle.result.elapsed_s
            n_cycles += 1

    stack = Stack(config).start()
    try:
        assert stack.mapper is not None and stack.mapper_process is not None
        if not stack.wait_mapper(60.0):
            raise RuntimeError("the mapper process did not answer within 60 s")
        stack.mapper.add_listener(on_cycle)
        mapper_pid = stack.mapper_process.status().pid or 0
        dashboard = stack.dashboard
        if dashboard is not None:
            print(READY + dashboard.url, flush=True)
            deadline = time.monotonic() + client_timeout_s
            while dashboard.stats().clients < clients and time.monotonic() < deadline:
                time.sleep(0.1)
        time.sleep(warmup_s)
        s0 = None if dashboard is None else dashboard.stats()
        t0 = time.monotonic()
        recording.set()
        n = 0
        while n < len(memory):
            t = time.monotonic() - t0
            memory[n] = (t, rss_mb(), rss_mb(mapper_pid))
            n += 1
            if t >= seconds:
                break
            time.sleep(min(1.0, max(0.0, seconds - t)))
        recording.clear()
        memory = memory[:n]
        elapsed = float(memory[-1, 0])
        result: dict[str, Any] = {
            "dashboard": with_dashboard,
            "hands": hands,
            "seconds": elapsed,
            "mapper": percentiles_us(cycle_s[:n_cycles]),
            "glove_dropped": stack.mapper.counters()["glove"]["dropped"],
        }
        if dashboard is not None and s0 is not None:
            s1 = dashboard.stats()
            result["scene_update_hz"] = (s1.scene_updates - s0.scene_updates) / elapsed
            result["tick_ms_median"] = s1.tick_ms_median
            result["tick_ms_p99"] = s1.tick_ms_p99
            result["clients"] = s1.clients
        t_mem, mb = memory[:, 0], memory[:, 1] + memory[:, 2]
        result["rss_mb_start"], result["rss_mb_end"] = float(mb[0]), float(mb[-1])
        result["mapper_rss_mb_start"], result["mapper_rss_mb_end"] = float(memory[0, 2]), float(memory[-1, 2])
        half = len(mb) // 2
        result["rss_mb_slope_per_min"] = float(np.polyfit(t_mem[half:], mb[half:], 1)[0] * 60) if half >= 2 else 0.0
        every = max(1, len(memory) // 20)
        # (t [s], this process [MB], the mapper process [MB])
        result["rss_mb_series"] = np.round(memory[::every], 1).tolist()
        return result
    finally:
        stack.stop()


@contextlib.contextmanager
def _phase_process(
    with_dashboard: bool,
    seconds: float,
    clients: int,
    warmup_s: float,
    switch_interval_s: float | None,
    hands: int = 1,
) -> Iterator[subprocess.Popen]:
    """The child that runs one phase; killed (with its mapper) if it still runs when the block ends."""
    cmd = [
        sys.executable,
        "-m",
        "app.bench.dashboard",
        "--phase",
        "with" if with_dashboard else "without",
        "--seconds",
        str(seconds),
        "--clients",
        str(clients),
        "--warmup",
        str(warmup_s),
        "--hands",
        str(hands),
    ]
    if switch_interval_s is not None:
        cmd += ["--switch-interval", str(switch_interval_s)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def _read_result(proc: subprocess.Popen, clients: list[Any] | None = None) -> dict:
    assert proc.stdout is not None
    for line in proc.stdout:
        if line.startswith(RESULT):
            proc.wait(30)
            return json.loads(line[len(RESULT) :])
    proc.wait(30)
    raise RuntimeError(f"benchmark phase ended without a result (exit {proc.returncode})")


def browser_harness() -> ModuleType:
    """The checkout's tests/browser.py: headless Chromium and a page instrumented to count what it receives.

    It is test tooling (it wraps the page's websocket worker and reads viser's message names), so it
    lives with the tests, outside the package: the browser benchmarks run from a checkout with the
    dev extra, and an installed package says so instead.
    """
    return test_tool("browser.py", "handmap bench --dashboard and --two-hands drive headless Chromium")


def test_tool(file_name: str, who: str) -> ModuleType:
    """The checkout's tests/<file_name>, loaded once as a module; `who` needs it (for the error without it)."""
    path = PACKAGE.parent / "tests" / file_name
    if INSTALLED or not path.is_file():
        raise HandmapError(
            f"{who} through the test harness tests/{file_name}, which is not here ({path}): run it in a "
            "checkout of handmap after the README's test command"
        )
    name = f"handmap_tests_{path.stem}"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, path)
        assert spec is not None and spec.loader is not None
        module = sys.modules[name] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    return sys.modules[name]


def with_phase(
    seconds: float,
    clients: int,
    warmup_s: float = 3.0,
    nice: int | None = None,
    switch_interval_s: float | None = None,
    browser_cpus: set[int] | None = None,
    hands: int = 1,
) -> dict:
    """One phase with the dashboard of `hands` hands and `clients` headless browsers (niced / pinned if asked)."""
    harness = browser_harness()
    headless_browser, open_dashboard, renice_browsers = (
        harness.headless_browser, harness.open_dashboard, harness.renice_browsers
    )  # fmt: skip

    if browser_cpus is not None and nice is None:
        nice = 0
    with _phase_process(True, seconds, clients, warmup_s, switch_interval_s, hands) as proc:
        assert proc.stdout is not None
        url = None
        for line in proc.stdout:
            if line.startswith(READY):
                url = line[len(READY) :].strip()
                break
        if url is None:
            proc.wait(30)
            raise RuntimeError("the dashboard phase did not serve a page")
        with headless_browser(nice=nice) as browser:
            pages = [open_dashboard(browser, url) for _ in range(clients)]
            if nice is not None:
                renice_browsers(nice, cpus=browser_cpus)
            counts0 = [p.received() for p in pages]
            # keep Playwright pumping events while the child measures, then collect its result
            box: dict[str, Any] = {}

            def read() -> None:
                box["result"] = _read_result(proc)

            reader = threading.Thread(target=read, daemon=True)
            t0 = time.monotonic()
            reader.start()
            while reader.is_alive():
                if nice is not None:
                    renice_browsers(nice, cpus=browser_cpus)
                if pages:
                    pages[0].page.wait_for_timeout(500)
                else:
                    time.sleep(0.5)
            span = time.monotonic() - t0
            result = box["result"]
            counts1 = [p.received() for p in pages]
    pairs = list(zip(counts0, counts1, strict=True))
    result["client_frames_per_s"] = [(c1["batches"] - c0["batches"]) / span for c0, c1 in pairs]
    result["client_scene_updates_per_s"] = [(c1["scene"] - c0["scene"]) / span for c0, c1 in pairs]
    return result


def dashboard_benchmark(
    seconds: float = 20.0,
    repeats: int = 2,
    clients: int = 2,
    warmup_s: float = 3.0,
    nice: int | None = None,
    switch_interval_s: float | None = None,
    browser_cpus: set[int] | None = None,
) -> dict:
    """Alternate `repeats` phases without and with the dashboard (+ `clients` headless browsers)."""
    phases: list[dict] = []
    for _ in range(repeats):
        with _phase_process(False, seconds, 0, warmup_s, switch_interval_s) as proc:
            phases.append(_read_result(proc))
        phases.append(with_phase(seconds, clients, warmup_s, nice, switch_interval_s, browser_cpus))
    without = [p for p in phases if not p["dashboard"]]
    with_ = [p for p in phases if p["dashboard"]]
    p99_without = float(np.median([p["mapper"]["p99_us"] for p in without]))
    p99_with = float(np.median([p["mapper"]["p99_us"] for p in with_]))
    return {
        "seconds_per_phase": seconds,
        "clients": clients,
        "browser_nice": nice,
        "phases": phases,
        "mapper_p99_us_without": p99_without,
        "mapper_p99_us_with": p99_with,
        "p99_ratio": p99_with / p99_without if p99_without > 0 else float("nan"),
        "scene_update_hz": float(np.median([p["scene_update_hz"] for p in with_])),
        "tick_ms_median": float(np.median([p["tick_ms_median"] for p in with_])),
        "client_frames_per_s": [f for p in with_ for f in p["client_frames_per_s"]],
        "client_scene_updates_per_s": [f for p in with_ for f in p["client_scene_updates_per_s"]],
    }


def memory_benchmark(
    minutes: float, clients: int = 2, nice: int | None = None, browser_cpus: set[int] | None = None
) -> dict:
    """One long "with" phase: the dashboard with browsers for `minutes`; RSS over time."""
    phase = with_phase(60.0 * minutes, clients, nice=nice, browser_cpus=browser_cpus)
    return {
        "minutes": minutes,
        "clients": clients,
        "rss_mb_start": phase["rss_mb_start"],
        "rss_mb_end": phase["rss_mb_end"],
        "rss_mb_slope_per_min": phase["rss_mb_slope_per_min"],
        "rss_mb_series": phase["rss_mb_series"],
        "scene_update_hz": phase["scene_update_hz"],
        "mapper": phase["mapper"],
    }


def hands_benchmark(seconds: float = 20.0, repeats: int = 2, clients: int = 1) -> dict:
    """The dashboard thread's tick time with one hand and with two, phases alternating (one, two, one,
    two, ...) in one run, each phase a fresh child with `clients` headless browsers at nice 19."""
    phases = [with_phase(seconds, clients, nice=19, hands=hands) for _ in range(repeats) for hands in (1, 2)]

    def medians(hands: int) -> dict[str, float]:
        mine = [p for p in phases if p["hands"] == hands]
        return {
            key: float(np.median([p[key] for p in mine]))
            for key in ("tick_ms_median", "tick_ms_p99", "scene_update_hz")
        }

    return {
        "seconds_per_phase": seconds,
        "clients": clients,
        "phases": phases,
        "one_hand": medians(1),
        "two_hands": medians(2),
    }


def format_hands(result: dict) -> str:
    """Human-readable lines of hands_benchmark."""
    lines = [
        f"dashboard tick, one hand vs two ({result['clients']} client(s) at nice 19, "
        f"{result['seconds_per_phase']:g} s per phase):"
    ]
    for p in result["phases"]:
        lines.append(
            f"  {p['hands']} hand(s): tick median {p['tick_ms_median']:.2f} ms, p99 {p['tick_ms_p99']:.2f} ms; "
            f"scene {p['scene_update_hz']:.1f} updates/s; first hand's mapper p99 {p['mapper']['p99_us']:.0f} us"
        )
    one, two = result["one_hand"], result["two_hands"]
    ratio = two["tick_ms_median"] / one["tick_ms_median"]
    lines.append(
        f"  medians: one hand {one['tick_ms_median']:.2f} ms (p99 {one['tick_ms_p99']:.2f}), two hands "
        f"{two['tick_ms_median']:.2f} ms (p99 {two['tick_ms_p99']:.2f}): x{ratio:.2f}"
    )
    return "\n".join(lines)


def format_dashboard(result: dict) -> str:
    """Human-readable lines for the benchmark printout."""
    lines = [
        f"dashboard ({result['clients']} headless Chromium clients, {result['seconds_per_phase']:g} s per phase"
        + (f", browsers at nice {result['browser_nice']}" if result["browser_nice"] is not None else "")
        + "):"
    ]
    for p in result["phases"]:
        m = p["mapper"]
        line = (
            f"  {'with   ' if p['dashboard'] else 'without'}: mapper cycle median {m['median_us']:.0f} us, "
            f"p99 {m['p99_us']:.0f} us, max {m['max_us']:.0f} us ({m['n']} cycles)"
        )
        if p["dashboard"]:
            frames = ", ".join(f"{f:.0f}" for f in p["client_frames_per_s"])
            scene = ", ".join(f"{f:.1f}" for f in p["client_scene_updates_per_s"])
            line += (
                f"; scene {p['scene_update_hz']:.1f} updates/s sent, {scene} received per client "
                f"({frames} frames/s); tick {p['tick_ms_median']:.1f} ms (p99 {p['tick_ms_p99']:.1f})"
            )
        line += f"; RSS {p['rss_mb_start']:.0f} -> {p['rss_mb_end']:.0f} MB"
        lines.append(line)
    lines.append(
        f"  mapper p99 with/without: {result['mapper_p99_us_with']:.0f} / {result['mapper_p99_us_without']:.0f} us"
        f" = {result['p99_ratio']:.2f}x (target <= 1.2x); scene updates {result['scene_update_hz']:.1f}/s"
    )
    if "memory" in result:
        mem = result["memory"]
        lines.append(
            f"  memory over {mem['minutes']:g} min: {mem['rss_mb_start']:.0f} -> {mem['rss_mb_end']:.0f} MB "
            f"(second half: {mem['rss_mb_slope_per_min']:+.2f} MB/min)"
        )
    return "\n".join(lines)


def add_bench_arguments(p: argparse.ArgumentParser) -> None:
    """The options of `handmap bench --dashboard`."""
    g = p.add_argument_group("dashboard benchmark (--dashboard)")
    g.add_argument("--dashboard-seconds", type=float, default=20.0, help="seconds per phase (default 20)")
    g.add_argument(
        "--dashboard-repeats",
        type=int,
        default=2,
        help="without/with pairs per setting (default 2; 0: memory run only)",
    )
    g.add_argument("--dashboard-clients", type=int, default=2, help="headless browser clients (default 2)")
    g.add_argument(
        "--memory-minutes", type=float, default=0.0, help="also a long run with the clients: memory over time"
    )


def format_memory(memory: dict) -> str:
    """One line of memory_benchmark's result."""
    return (
        f"memory over {memory['minutes']:g} min with {memory['clients']} clients: {memory['rss_mb_start']:.0f} -> "
        f"{memory['rss_mb_end']:.0f} MB (second half {memory['rss_mb_slope_per_min']:+.2f} MB/min)"
    )


def run_from_args(args: argparse.Namespace, info: dict) -> int:
    """`handmap bench --dashboard`: two settings of the browsers, then optionally the long memory run.

    - as launched: Chromium as it runs by itself (as root it raises its display threads to nice -8);
    - as remote clients: every browser thread at nice 19 and on CPU 1 only, standing for browsers
      on the operators' own machines (the 3D view is software-rendered here, and two such clients
      take more CPU than the whole mapper, glove and robot).
    """
    seconds, repeats, clients = args.dashboard_seconds, args.dashboard_repeats, args.dashboard_clients
    n_cpus = os.cpu_count() or 1
    cpus = {n_cpus - 1} if n_cpus > 1 else None
    results: dict[str, Any] = {"machine": info}
    if repeats > 0:  # --dashboard-repeats 0: only the memory run
        results["as_launched"] = dashboard_benchmark(seconds, repeats, clients)
        print("browsers as launched:")
        print(format_dashboard(results["as_launched"]))
        results["remote_like"] = dashboard_benchmark(seconds, repeats, clients, nice=19, browser_cpus=cpus)
        print(f"browsers at nice 19 on CPU {cpus} (standing for remote clients):")
        print(format_dashboard(results["remote_like"]))
    if args.memory_minutes > 0:
        results["memory"] = memory_benchmark(args.memory_minutes, clients, nice=19, browser_cpus=cpus)
        print(format_memory(results["memory"]))
    write_json(args.json, results)
    return 0


def run_hands_from_args(args: argparse.Namespace, info: dict) -> int:
    """`handmap bench --two-hands`: hands_benchmark, printed and written to --json."""
    result = hands_benchmark(args.dashboard_seconds, max(1, args.dashboard_repeats), args.dashboard_clients)
    print(format_hands(result))
    write_json(args.json, {"machine": info, "two_hands": result})
    return 0


def main(argv: list[str] | None = None) -> int:
    """Child entry point: one phase, its result as one JSON line."""
    p = argparse.ArgumentParser(description="one phase of the dashboard benchmark (run by handmap bench --dashboard)")
    p.add_argument("--phase", choices=("with", "without"), required=True)
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--clients", type=int, default=2)
    p.add_argument("--warmup", type=float, default=3.0)
    p.add_argument("--client-timeout", type=float, default=90.0)
    p.add_argument("--switch-interval", type=float, help="sys.setswitchinterval [s] (default: Python's)")
    p.add_argument("--hands", type=int, choices=(1, 2), default=1, help="one hand, or the left and the right one")
    args = p.parse_args(argv)
    if args.switch_interval is not None:
        sys.setswitchinterval(args.switch_interval)
    logging.basicConfig(level=logging.WARNING)
    result = run_phase(args.phase == "with", args.seconds, args.clients, args.warmup, args.client_timeout, args.hands)
    print(RESULT + json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
