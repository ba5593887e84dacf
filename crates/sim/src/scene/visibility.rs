//! Which points both sensors can see: the box corners the paper calibrates on must lie in
//! the nodding laser's reach and in the camera image, with a clear line of sight from each.

use serde::{Deserialize, Serialize};

use super::{CompiledScene, Shape, SurfaceId};
use scanrig_core::geometry::{LaserPose, RigCamera, Vec3, tilts_through_point};
use scanrig_core::rig::ScannerMechanics;

/// How much shorter than the sight line a hit must be to count as an occluder: a ray aimed at
/// a corner meets its own box at the corner, within rounding.
const SIGHT_TOLERANCE_M: f64 = 1e-6;

/// Where the nodding laser can measure: tilts, ranges and beam angles (inclusive bounds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaserEnvelope {
    pub mechanics: ScannerMechanics,
    pub tilt_rad: [f64; 2],
    pub range_m: [f64; 2],
    pub beam_angle_rad: [f64; 2],
}

/// How the laser sees a point: at which tilt, range and beam angle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LaserSighting {
    pub tilt_rad: f64,
    pub range_m: f64,
    pub beam_angle_rad: f64,
}

/// Corner `corner` (see [`super::BoxShape::corners_m`]) of box `surface`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxCorner {
    pub surface: SurfaceId,
    pub corner: u8,
    pub position_m: Vec3,
}

/// A box corner seen by both sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VisibleCorner {
    pub corner: BoxCorner,
    /// Raw-image pixel.
    pub pixel: [f64; 2],
    pub laser: LaserSighting,
}

fn within([low, high]: [f64; 2], x: f64) -> bool {
    (low..=high).contains(&x)
}

impl CompiledScene {
    /// Every corner of every box (not stands), in surface then corner order.
    pub fn box_corners(&self) -> Vec<BoxCorner> {
        let mut corners = Vec::new();
        for (index, surface) in self.scene().surfaces.iter().enumerate() {
            if let (Shape::Box(b), Ok(id)) = (&surface.shape, u32::try_from(index)) {
                corners.extend(
                    b.corners_m()
                        .into_iter()
                        .zip(0u8..)
                        .map(|(position_m, corner)| BoxCorner {
                            surface: SurfaceId(id),
                            corner,
                            position_m,
                        }),
                );
            }
        }
        corners
    }

    /// How the laser can see `p_m` within `envelope` with nothing in the way; of the two
    /// tilts whose scan plane holds the point, the one nearer to level that works.
    pub fn laser_sighting(&self, envelope: &LaserEnvelope, p_m: Vec3) -> Option<LaserSighting> {
        tilts_through_point(&envelope.mechanics, p_m)?
            .into_iter()
            .filter(|&tilt| within(envelope.tilt_rad, tilt))
            .find_map(|tilt_rad| {
                let pose = LaserPose::new(&envelope.mechanics, tilt_rad);
                let [x, y, _] = pose.to_laser_frame(p_m);
                let sighting = LaserSighting {
                    tilt_rad,
                    range_m: x.hypot(y),
                    beam_angle_rad: y.atan2(x),
                };
                (within(envelope.range_m, sighting.range_m)
                    && within(envelope.beam_angle_rad, sighting.beam_angle_rad)
                    && !self.is_blocked(pose.origin_m(), p_m, SIGHT_TOLERANCE_M))
                .then_some(sighting)
            })
    }

    /// The pixel where the camera sees `p_m`, if it is in the image with nothing in the way.
    pub fn camera_sighting(&self, camera: &RigCamera, p_m: Vec3) -> Option<[f64; 2]> {
        let pixel = camera.project_into_image(p_m)?;
        (!self.is_blocked(camera.centre_in_rig_m(), p_m, SIGHT_TOLERANCE_M)).then_some(pixel)
    }

    /// The box corners both the camera and the laser see: the ground truth for
    /// correspondence-based extrinsic calibration.
    pub fn visible_box_corners(
        &self,
        camera: &RigCamera,
        envelope: &LaserEnvelope,
    ) -> Vec<VisibleCorner> {
        self.box_corners()
            .into_iter()
            .filter_map(|corner| {
                Some(VisibleCorner {
                    pixel: self.camera_sighting(camera, corner.position_m)?,
                    laser: self.laser_sighting(envelope, corner.position_m)?,
                    corner,
                })
            })
            .collect()
    }
}
