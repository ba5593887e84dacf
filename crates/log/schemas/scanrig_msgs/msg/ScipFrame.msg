# One SCIP 2.0 response of a Hokuyo URG, exactly as read from the port: every byte from the
# first character of the echo line through the LF of the terminating blank line. The raw
# bytes are authoritative; /urg/scan is derived from them and replay decodes them again.
#
# "Host base" time: the host's monotonic clock mapped to the Unix epoch by the one offset
# stored in the file's scanrig.recording metadata, so it never jumps when NTP steps the
# wall clock. All times here are on it unless a field says otherwise.

std_msgs/Header header                  # stamp: host base time the last byte was read; frame_id: "laser"
uint64 sequence                         # responses read from this sensor since recording start, from 0; a gap means a lost response
builtin_interfaces/Time first_byte_time # host base time the first byte of the response was read
int64 wall_time_ns                      # host wall clock (CLOCK_REALTIME, ns since the Unix epoch) when the last byte was read; may step with NTP
uint32 discarded_bytes                  # bytes read since the previous response that belonged to no response (garbage, torn replies)
uint8[] data                            # the response bytes, echo line through the blank line
