"""What the browser gets beyond viser's own client: the logo, the theme colours and the help text.

They live in `web_assets/` at the top of the repository (app/ARCHITECTURE.md, "Packages"; shipped inside the
package, app/paths.py): `logo.svg`, `theme.toml` and `help.md`. A missing or broken file never
stops the dashboard: the defaults below are used and a warning says which file to fix.
"""

from __future__ import annotations

import base64
import logging
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from app.errors import HandmapError
from app.paths import shipped

log = logging.getLogger("app.dashboard")

WEB_ASSETS = shipped("web_assets")

RGB = tuple[int, int, int]


class DashboardError(HandmapError):
    """A dashboard setting or asset that cannot be used (names what would have worked)."""


def _rgb(value: Any, key: str) -> RGB:
    if not (isinstance(value, list | tuple) and len(value) == 3 and all(isinstance(v, int) for v in value)):
        raise DashboardError(f"theme {key}: expected [r, g, b] with integers 0-255, got {value!r}")
    if not all(0 <= v <= 255 for v in value):
        raise DashboardError(f"theme {key}: channels must be 0-255, got {value!r}")
    return (int(value[0]), int(value[1]), int(value[2]))


@dataclass(frozen=True)
class Theme:
    """Colours of the dashboard. RGB 0-255 for the scene, CSS colours for the plots."""

    brand: RGB = (31, 111, 139)  # viser brand colour (titlebar, sliders, buttons)
    dark_mode: bool = False
    control_width: str = "large"  # viser control panel width: small, medium, large
    title: str = "handmap"
    fingers: tuple[RGB, ...] = ((221, 72, 56), (240, 151, 31), (77, 164, 77), (52, 125, 214), (152, 86, 196))
    palm_point: RGB = (60, 60, 60)  # colour of the palm origin feature point
    ghost: RGB = (70, 150, 255)  # the measured robot
    robot: RGB = (104, 116, 142)  # a URDF robot's meshes (the D-H robot keeps its model's materials)
    robot_opacity: float = 0.7  # a URDF robot's meshes: its link frames (the feature points) sit inside them
    ghost_opacity: float = 0.22
    error_line: RGB = (200, 20, 20)
    cube: RGB = (150, 150, 150)  # edges of the normalized [-1, 1] cube
    grid: RGB = (200, 200, 200)
    plot: dict[str, Any] = field(
        default_factory=lambda: {
            "D": "#c0392b",
            "D_k1": "#7f8c8d",
            "joints": ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd"],
            "cycle": "#1f6f8b",
            "latency": "#e67e22",
            "rate": "#16a085",
            "tracking": "#8e44ad",
        }
    )

    def __post_init__(self) -> None:
        if self.control_width not in ("small", "medium", "large"):
            raise DashboardError(f"theme control_width: expected small, medium or large, got {self.control_width!r}")
        if len(self.fingers) != 5:
            raise DashboardError(f"theme fingers: expected 5 colours (thumb..little), got {len(self.fingers)}")
        for name in ("ghost_opacity", "robot_opacity"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise DashboardError(f"theme {name}: expected 0 < opacity <= 1, got {getattr(self, name)}")


def theme_from_dict(data: dict[str, Any]) -> Theme:
    """A Theme from the parsed `theme.toml` ([gui], [scene], [plots] tables); missing keys keep defaults."""
    gui, scene, plots = data.get("gui", {}), data.get("scene", {}), data.get("plots", {})
    d = Theme()
    kwargs: dict[str, Any] = {}
    if "brand" in gui:
        kwargs["brand"] = _rgb(gui["brand"], "gui.brand")
    for key in ("dark_mode", "control_width", "title"):
        if key in gui:
            kwargs[key] = gui[key]
    if "fingers" in scene:
        kwargs["fingers"] = tuple(_rgb(c, f"scene.fingers[{i}]") for i, c in enumerate(scene["fingers"]))
    for key in ("palm_point", "ghost", "robot", "error_line", "cube", "grid"):
        if key in scene:
            kwargs[key] = _rgb(scene[key], f"scene.{key}")
    for key in ("ghost_opacity", "robot_opacity"):
        if key in scene:
            kwargs[key] = float(scene[key])
    kwargs["plot"] = {**d.plot, **plots}
    return Theme(**kwargs)


def load_theme(path: Path | None = None) -> Theme:
    """The theme in `path` (default web_assets/theme.toml), or the defaults with a warning."""
    path = path or WEB_ASSETS / "theme.toml"
    try:
        with path.open("rb") as fh:
            return theme_from_dict(tomllib.load(fh))
    except (OSError, tomllib.TOMLDecodeError, DashboardError, TypeError, ValueError) as e:
        log.warning("dashboard: theme %s not used (%s); using the default colours", path, e)
        return Theme()


def logo_data_url(path: Path | None = None) -> str | None:
    """The logo as a data: URL for the titlebar (viser serves only its own client files), or None."""
    path = path or WEB_ASSETS / "logo.svg"
    try:
        data = path.read_bytes()
    except OSError as e:
        log.warning("dashboard: logo %s not found (%s); the titlebar shows text only", path, e.strerror)
        return None
    mime = "image/svg+xml" if path.suffix == ".svg" else "image/png"
    return f"data:{mime};base64,{base64.b64encode(data).decode()}"


def help_markdown(path: Path | None = None) -> str:
    """The help text shown in the GUI's Help tab (markdown)."""
    path = path or WEB_ASSETS / "help.md"
    try:
        return path.read_text()
    except OSError as e:
        log.warning("dashboard: help text %s not found (%s)", path, e.strerror)
        return "The help text (web_assets/help.md) is missing."
