# Start-up handshake: every service announces itself about every 100 ms after creating its
# endpoints, until it sees the first Clock. The plant starts only when all expected services
# have said hello. service: NUL-padded ASCII name. Not recorded (its count is not deterministic).
flatflow_msgs/SeqStamp header
uint8[16] service
