# One poll of the servo controller (Pololu Maestro). Times are on the host base (see
# ScipFrame.msg). Replay interpolates the tilt angle at every beam's time from these polls.

std_msgs/Header header              # stamp: host base time the Get Position reply was read; frame_id: "rig"
builtin_interfaces/Time request_time # host base time the Get Position request was written; the position was sampled between the two
uint8 channel                       # controller channel, 0-23
uint16 position_quarter_us          # the controller's commanded pulse width after its speed/acceleration limits, 1/4 us; not a measured shaft position
bool moving                         # Get Moving State: true while any channel is still moving toward its target
uint16 error_bits                   # Get Errors (reading clears them): bit 0 serial signal, 1 overrun, 2 RX buffer full, 3 CRC, 4 protocol, 5 serial timeout, 6 script stack, 7 script call stack, 8 script program counter
float64 angle_rad                   # tilt angle (rad) of position_quarter_us through the recorder's nominal servo model
