# One command written to the servo controller (Pololu Maestro). Times are on the host base
# (see ScipFrame.msg).

uint8 KIND_TARGET = 0
uint8 KIND_SPEED = 1
uint8 KIND_ACCELERATION = 2
uint8 KIND_GO_HOME = 3

std_msgs/Header header # stamp: host base time the command's last byte was written; frame_id: "rig"
uint8 channel          # controller channel, 0-23
uint8 kind             # one of KIND_*
uint16 value           # TARGET: pulse width in 1/4 us (6000 = 1500 us; 0 = pulses off); SPEED: (1/4 us) per 10 ms, 0 = unlimited; ACCELERATION: (1/4 us) per 10 ms per 80 ms, 0 = unlimited; GO_HOME: 0
float64 angle_rad      # TARGET: the tilt angle (rad) the recorder's nominal servo model gives for the pulse; NaN for other kinds
