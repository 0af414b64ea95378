"""Benchmarks of the running system (separate processes over real Zenoh on loopback).

- `latency`: glove-to-command latency through the mapper, next to a raw relay and the raw one-way
  transport, split into stages (`handmap bench --latency`).
- `soak`: the mapper process's memory over a long run (`handmap bench --soak SECONDS`).
- `relay`: the raw relay process the latency benchmark puts in the mapper's place.
- `children`: the benchmark's child processes (log files, SIGTERM then SIGKILL, RSS).

The mapping engine's own figures are in `app/mapping/bench.py`, the simulation's in `app/robot/bench.py`.
"""
