# Published once by each service when it ends: what it published, so that the logger can
# check that the bag lost nothing. counts[len..] are zero.
flatflow_msgs/SeqStamp header
uint8[16] service
uint32 len
flatflow_msgs/TopicCount[4] counts
