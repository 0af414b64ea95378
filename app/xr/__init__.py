"""The headset page (WebXR hand tracking): its node (`node.py`), the joint table (`joints.py`) and its
certificate (`certificate.py`). Only this constant is here, so that `demo` and `serve` read their
options without loading the page's server unless `--xr` asks for it."""

XR_PORT = 8443  # the headset page's default port
