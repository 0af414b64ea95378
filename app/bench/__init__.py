"""Benchmarks: every figure `handmap bench` prints (collected on app/BENCHMARKS.md); nothing at run time imports this.

- `mapping`: the mapping engine (cycle times per optimizer, evaluations, batch rate, D against k = 1)
  and robots side by side (`--robot`).
- `robot`: the MuJoCo simulation's step rate (`--sim`).
- `dashboard`: the demo with and without the dashboard and browsers (`--dashboard`).
- `latency`: glove-to-command latency through the mapper, next to a raw relay and the raw one-way
  transport, split into stages (`handmap bench --latency`).
- `soak`: the mapper process's memory over a long run (`handmap bench --soak SECONDS`).
- `relay`: the raw relay process the latency benchmark puts in the mapper's place.
- `children`: the benchmark's child processes (log files, SIGTERM then SIGKILL, RSS).
- `stats`: percentiles of timings.
- `page`: app/BENCHMARKS.md from `handmap bench --json` files (`python -m app.bench.page`).
"""
