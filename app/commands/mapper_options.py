"""The mapper options `handmap map` and `handmap mapper` share: models and MapperConfig settings."""

from __future__ import annotations

import argparse

from app.mapping.mapper import OPTIMIZERS, MapperConfig
from app.mapping.normalization import GROUPINGS


def add_mapper_arguments(p: argparse.ArgumentParser) -> None:
    """--human, --robot, --optimizer, --bounds, --eps, --sweeps, --grouping (defaults: MapperConfig's)."""
    d = MapperConfig()
    p.add_argument("--human", default="human_default", help="human hand model (default: human_default)")
    p.add_argument("--robot", default="seed_robot", help="robot hand model (default: seed_robot)")
    p.add_argument("--optimizer", default=d.optimizer, choices=OPTIMIZERS, help="default: golden (the seed's)")
    p.add_argument("--bounds", nargs=2, type=float, default=(d.lo[0], d.hi[0]), metavar=("LO", "HI"), help="k bounds")
    p.add_argument("--eps", type=float, default=d.eps, help=f"golden-section tolerance (default {d.eps})")
    p.add_argument("--sweeps", type=int, default=d.sweeps, help=f"coordinate-wise passes (default {d.sweeps})")
    p.add_argument("--grouping", default=d.grouping, choices=GROUPINGS, help="normalization grouping")


def mapper_config_from_args(args: argparse.Namespace) -> MapperConfig:
    """The MapperConfig the options describe; raises ConfigError naming the bad one."""
    lo, hi = args.bounds
    return MapperConfig(
        lo=lo, hi=hi, eps=args.eps, sweeps=args.sweeps, optimizer=args.optimizer, grouping=args.grouping
    )
