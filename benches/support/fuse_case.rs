//! The sweep and frame the fusion benches fuse: the virtual rig's default scene seen by the
//! nominal rig, 80 scans × 682 beams with URG range noise, and a 752×480 frame.

use image::RgbImage;
use scanrig::fuse::{Projector, TimedFrame};
use scanrig_core::geometry::RigCamera;
use scanrig_sim::scene::Scene;
use scanrig_sweep::OrganizedSweep;

use crate::fuse_support;

pub struct FuseCase {
    pub camera: RigCamera,
    pub image: RgbImage,
    pub sweep: OrganizedSweep,
}

pub fn calibration_area() -> FuseCase {
    let (camera, mechanics) = fuse_support::nominal_rig();
    let scene = Scene::calibration_area();
    let compiled = scene.compile_at(0.0).expect("scene");
    let image = fuse_support::render(&scene, camera);
    let sweep =
        fuse_support::laser_sweep(&compiled, &mechanics, [-0.35, 0.25], 80, Some(3), 0).sweep;
    FuseCase {
        camera,
        image,
        sweep,
    }
}

impl FuseCase {
    pub fn projector(&self) -> Projector {
        Projector::Camera(self.camera)
    }

    /// The frame, stamped in the middle of the sweep's second.
    pub fn frames(&self) -> [TimedFrame<'_>; 1] {
        [TimedFrame {
            stamp_ns: 1_000_000_000,
            image: &self.image,
        }]
    }
}
