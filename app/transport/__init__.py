"""The Zenoh transport of handmap (REFERENCE.md section 9); the only package that imports zenoh.

- `keys`: the key expressions under a prefix and a hand id (`Keys`).
- `codec`: the JSON JointState-shaped message, `encode_joints` / `decode_joints` (typed `Reject`s).
- `metrics`: the `mapper/metrics` message, one msgspec schema (`encode_metrics`, `decode_metrics`).
- `session`: `SessionConfig`, `open_session`, per-stream QoS (`GLOVE`, `COMMAND`, ...) and
  `declare_publisher`.
- `mailbox`: the newest-wins hand-over from a Zenoh callback to a node's loop thread, with counters.
- `ratelimit`: `RejectLog`, one log line per rejection reason per period, with the count.

Importing `app.transport` itself imports nothing heavy; import the submodule you need.
"""
