# How many messages a service published on one topic. topic: NUL-padded ASCII name.
uint8[32] topic
uint64 published
