# handmap on one Docker host: a Zenoh router and every node as a Zenoh client of it.
# Needs Docker Compose v2 (`docker compose`; Compose v1's `docker-compose` 1.29 refuses `name:`).
#
#   docker compose -f docker/compose.yaml up --build        # router, robot, dashboard, demo glove
#   open http://localhost:8080                               # the dashboard (it runs the mapper)
#
# `handmap serve` is the dashboard *and* the mapper. To run without the dashboard, start the
# headless mapper instead (never both: two mappers would both command the robot):
#
#   docker compose -f docker/compose.yaml up router robot mapper glove
#
# Nodes on other machines join through the router's published port 7447
# (`--mode client --connect tcp/<this-host>:7447`); see docker/README.md.
name: handmap

x-handmap: &handmap
  image: handmap:latest
  build:
    context: ..
    dockerfile: docker/Dockerfile
  restart: unless-stopped
  depends_on: [router]

services:
  router:
    # The router's release should match eclipse-zenoh's (1.10.x): `pip show eclipse-zenoh`.
    image: ${ZENOH_IMAGE:-eclipse/zenoh:1.10.2}
    command: ["--listen", "tcp/0.0.0.0:7447", "--no-multicast-scouting"]
    ports: ["7447:7447"]
    restart: unless-stopped

  robot:
    <<: *handmap
    command: ["robot", "--mode", "client", "--connect", "tcp/router:7447"]

  mapper:
    <<: *handmap
    profiles: ["headless"]
    command: ["mapper", "--mode", "client", "--connect", "tcp/router:7447"]
    cap_add: ["SYS_NICE"]  # lets the mapper's loop thread run at real-time priority (SCHED_FIFO)

  dashboard:
    <<: *handmap
    command: ["serve", "--mode", "client", "--connect", "tcp/router:7447", "--host", "0.0.0.0"]
    ports: ["8080:8080"]
    cap_add: ["SYS_NICE"]  # for the mapper process it starts (real-time priority)

  glove:
    <<: *handmap
    command: ["glove", "--mode", "client", "--connect", "tcp/router:7447", "--motion", "pinch_power", "--rate", "100"]
