# One image with the flatflow binary; compose.yaml runs every service from it.
#
# With a registry: `docker compose build` (or `docker build .`) compiles in `build` and
# copies the binary onto debian:bookworm-slim (the last stage, `runtime`).
# Without one (nothing can be pulled): `scripts/images` builds the binary on the host,
# gathers it with the shared libraries it links into .image/rootfs/, and builds the stage
# `host-binary` FROM scratch (`--target host-binary --build-arg RUNTIME_IMAGE=scratch`).
# That stage comes first so that the classic builder, which builds every stage up to its
# target, never reaches the stages that pull. Neither image holds a shell or build tools.
ARG RUNTIME_IMAGE=debian:bookworm-slim

FROM ${RUNTIME_IMAGE} AS host-binary
COPY .image/rootfs/ /
COPY config /flatflow/config
# The learned shapers' committed models (`--shaper dnn|densenet` looks in ./models).
COPY models /flatflow/models
WORKDIR /flatflow
ENTRYPOINT ["/usr/local/bin/flatflow"]

FROM rust:1-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bin flatflow

FROM ${RUNTIME_IMAGE} AS runtime
COPY --from=build /src/target/release/flatflow /usr/local/bin/flatflow
COPY config /flatflow/config
COPY models /flatflow/models
WORKDIR /flatflow
ENTRYPOINT ["/usr/local/bin/flatflow"]
