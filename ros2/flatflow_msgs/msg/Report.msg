# Published once by each service when it ends: what it published, so that the logger can
# check that the bag lost nothing, and what it refused per subscribed topic (malformed:
# did not decode; implausible: decoded but contradicted the run). counts[len..] and
# rejected[rejected_len..] are zero.
flatflow_msgs/SeqStamp header
uint8[16] service
uint32 len
flatflow_msgs/TopicCount[4] counts
uint32 rejected_len
flatflow_msgs/TopicRejections[4] rejected
