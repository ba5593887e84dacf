# One TM1 exchange with a Hokuyo URG in time-adjust mode, for device-to-host clock
# synchronisation. Times are on the host base (see ScipFrame.msg).

std_msgs/Header header               # stamp: host base time the reply's last byte was read; frame_id: "laser"
builtin_interfaces/Time send_time    # host base time the TM1 request's last byte was written
builtin_interfaces/Time receive_time # host base time the reply's last byte was read
uint32 device_ms                     # the URG's 24-bit millisecond counter from the reply, raw (not unwrapped)
uint32 burst                         # index of the TM0 ... TM2 burst this sample belongs to, from 0
string tag                           # the request's unique ;tag, echoed by the sensor
