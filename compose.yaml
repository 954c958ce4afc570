# The pipeline as containers, one service each, over zenoh. Docker networks carry no
# multicast, so nothing relies on scouting: the `router` container is a zenoh router
# (`flatflow router`) listening on tcp/7447, and every service, the logger included, is a
# zenoh client connecting to it. The router keeps running after the flight: Ctrl-C ends it.
#
#   docker compose run --rm config        # writes /shared/run.toml (FMPC on test-1)
#   docker compose up                     # flies it; the bag lands in ./bags/compose.mcap
#
# Swap a service without touching the others, e.g. the PD controller or a learned shaper:
#   FLATFLOW_CONTROLLER=pd docker compose run --rm config && docker compose up
#   FLATFLOW_SHAPER=densenet docker compose run --rm config && docker compose up
# iceoryx2 across containers would need /dev/shm and /tmp/iceoryx2 shared (ipc: host);
# zenoh is the transport here.
x-service: &service
  image: flatflow:latest
  build: .
  volumes:
    - ./bags:/flatflow/bags
    - shared:/shared
  depends_on: [router]
  command: ["--help"]

services:
  router:
    image: flatflow:latest
    build: .
    command: ["router", "--listen", "tcp/0.0.0.0:7447"]
  logger:
    <<: *service
    command: ["service", "logger", "--transport", "zenoh", "--mode", "client", "--connect", "tcp/router:7447",
              "--config", "/shared/run.toml", "--bag", "/flatflow/bags/compose.mcap"]
  config:
    <<: *service
    profiles: ["setup"]
    entrypoint: ["sh", "-c"]
    command: ["flatflow config --controller ${FLATFLOW_CONTROLLER:-fmpc} --shaper ${FLATFLOW_SHAPER:-none} --trajectory ${FLATFLOW_TRAJECTORY:-1} > /shared/run.toml"]
  estimator:
    <<: *service
    command: ["service", "estimator", "--transport", "zenoh", "--mode", "client", "--connect", "tcp/router:7447", "--config", "/shared/run.toml"]
  reference:
    <<: *service
    command: ["service", "reference", "--transport", "zenoh", "--mode", "client", "--connect", "tcp/router:7447", "--config", "/shared/run.toml"]
  shaper:
    <<: *service
    command: ["service", "shaper", "--transport", "zenoh", "--mode", "client", "--connect", "tcp/router:7447", "--config", "/shared/run.toml"]
  controller:
    <<: *service
    command: ["service", "controller", "--transport", "zenoh", "--mode", "client", "--connect", "tcp/router:7447", "--config", "/shared/run.toml"]
  plant:
    <<: *service
    depends_on: [router, logger, estimator, reference, shaper, controller]
    command: ["service", "plant", "--transport", "zenoh", "--mode", "client", "--connect", "tcp/router:7447", "--config", "/shared/run.toml"]

volumes:
  shared:
