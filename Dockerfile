# One image with the flatflow binary; compose.yaml runs each service from it.
# Not built in CI (no Docker engine on the build machines; tests/compose.rs runs the services
# of compose.yaml without containers); see README "Docker".
FROM rust:1-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bin flatflow

FROM debian:bookworm-slim
COPY --from=build /src/target/release/flatflow /usr/local/bin/flatflow
COPY config /flatflow/config
# The learned shapers' committed models (`--shaper dnn|densenet` looks in ./models).
COPY models /flatflow/models
WORKDIR /flatflow
ENTRYPOINT ["flatflow"]
