# Published by the plant once per control tick, before it waits for that tick's command.
# phase: 0 running, 1 end of run (no command is awaited).
flatflow_msgs/SeqStamp header
uint64 tick
uint8 phase
