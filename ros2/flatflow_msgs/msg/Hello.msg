# Start-up handshake: every service (the plant too) announces itself every 5 ms after creating
# its endpoints. heard: bit i set once the sender has received a hello from SERVICE_NAMES[i]
# (logger, estimator, reference, shaper, controller, plant): on every transport a hello comes
# after its sender's subscriptions, so the sender's publications now reach that service.
# The plant starts when every expected service has heard every other, and says so with
# go = 1. service: NUL-padded ASCII name. Not recorded (its count is not deterministic).
flatflow_msgs/SeqStamp header
uint8[16] service
uint8 heard
uint8 go
