# Messages a service received on one topic and refused. topic: NUL-padded ASCII name.
uint8[32] topic
uint64 malformed
uint64 implausible
