# Start or end of one scheduled sweep of the nodding scanner. Times are on the host base
# (see ScipFrame.msg); angles through the recorder's nominal servo model.

uint8 EVENT_START = 0
uint8 EVENT_END = 1
uint8 MODE_NODDING = 0
uint8 MODE_STEP = 1

std_msgs/Header header          # stamp: host base time of the event; frame_id: "rig"
uint8 event                     # EVENT_START or EVENT_END
uint8 mode                      # MODE_NODDING (continuous) or MODE_STEP (step-and-scan)
uint32 sweep_index              # sweeps of this recording, from 0
float64 start_angle_rad         # tilt angle the sweep starts at, rad
float64 end_angle_rad           # tilt angle the sweep ends at, rad
float64 angular_speed_rad_per_s # commanded tilt rate for MODE_NODDING, rad/s; 0 for MODE_STEP
uint32 scans_per_step           # MODE_STEP: scans taken at each step; 0 for MODE_NODDING
