"""The browser dashboard (viser): both hands posed live, feature points, error lines, the normalized
view, live plots and the controls of the mapper and the demo glove.

Modules: `server` (viser on loopback), `assets` (web_assets/: logo, theme, help), `scene` (3D view),
`plots` (uPlot and their history), `controls` (GUI inputs -> thread-safe setters), `status`
(the status panel), `recorder` (MCAP, CSV; `dataset_recording`: a LeRobot dataset by a child recorder), `task`
(a task scene and the base's gizmo), `feed` (cycles and robot/state in), `hand` (one
hand's parts of the page: one or two per dashboard), `app` (the Dashboard and its update thread);
the nodes of `handmap demo` / `serve` are started by `app/stack.py`, the dashboard benchmark is
`app/bench/dashboard.py`. Headless Chromium for the tests, the benchmark and the README's screenshot
is test tooling: `tests/browser.py`, `tests/screenshot.py`.

Only this package imports viser.
"""
