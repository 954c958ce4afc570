# Every flatflow message starts with this header (not std_msgs/Header: it carries a sequence number).
# seq: per-publisher sequence number, starts at 0, +1 per message.
# stamp_ns: simulated time in nanoseconds since the start of the run (the plant is the clock).
uint64 seq
uint64 stamp_ns
