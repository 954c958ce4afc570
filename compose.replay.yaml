# Override example: a bag player stands in for the plant, nothing else changes. The plant's
# topics (and the end-of-run reports) of a recorded bag are replayed over the router; the
# estimator, reference, shaper and controller answer them as they would the live plant, and
# the logger records a new bag, equal message for message to the replayed one (every service
# is a function of its inputs).
#
#   docker compose up                                                   # records bags/compose.mcap
#   FLATFLOW_REPLAY=compose FLATFLOW_BAG=replayed \
#     docker compose -f compose.yaml -f compose.replay.yaml up          # -> bags/replayed.mcap
services:
  plant:
    volumes:
      - certs-plant:/certs/plant:ro
      - ./bags:/flatflow/bags:ro
    # It presents the plant's certificate: the router lets it publish the plant's topics.
    command: ["replay", "/flatflow/bags/${FLATFLOW_REPLAY:-compose}.mcap", "--speed", "5",
              "--mode", "client", "--connect", "tls/router:7447", "--tls", "/certs", "--startup-ms", "3000",
              "--topics", "/plant/measurement,/plant/true_state,/plant/clock,/system/report",
              "--reports-from", "plant"]
