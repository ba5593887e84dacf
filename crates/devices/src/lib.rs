//! The rig's device back ends beside the laser: the servo controller ([`servo`], the Pololu
//! Maestro codec and driver) and the camera sources ([`camera`]: V4L2, GStreamer, a folder of
//! images, the socket protocol of the virtual camera).

pub mod camera;
pub mod servo;
