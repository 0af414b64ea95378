# handmap: every node (glove, mapper, robot, router, dashboard) in one image; the entrypoint is `handmap`.
#
#   docker build -f docker/Dockerfile -t handmap .          (from the repository root)
#   docker run --rm --network host handmap robot --mode client --connect tcp/192.168.1.10:7447
#
# No GPU, no display: the robot node steps MuJoCo headless; the dashboard serves a web page.
FROM python:3.11-slim

ENV PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    HANDMAP_CACHE_DIR=/opt/handmap/.cache \
    MUJOCO_GL=egl

# libgl1 + libegl1: MuJoCo's offscreen renderer (SimulatedHand.render); nothing else needs a system package.
RUN apt-get update \
    && apt-get install -y --no-install-recommends libgl1 libegl1 \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /opt/handmap
COPY pyproject.toml README.md ./
COPY app ./app
COPY hand_models ./hand_models
COPY web_assets ./web_assets

# A real install: hand_models/ and web_assets/ ship inside the package (app/paths.py). The copies
# are removed so that everything below runs the installed package, not the sources in this folder.
RUN pip install . && rm -rf app hand_models web_assets

# Pay the one-time costs in the image, not at every start: compile the numba kernels and compute
# the normalization bounds of the default hands (both kept in HANDMAP_CACHE_DIR).
RUN python -c "from app.mapping.node import MapperNode; MapperNode()"

RUN useradd --create-home --uid 1000 handmap && chown -R handmap /opt/handmap
USER handmap

# 7447: Zenoh (only the node that listens needs it published); 8080: the dashboard (handmap serve).
EXPOSE 7447 8080
ENTRYPOINT ["handmap"]
CMD ["--help"]
