//! Ground truth to export beside a simulated recording, so tests and users can measure what
//! calibration and replay got right: every surface's face planes, every box corner with how
//! each sensor sees it, and every checkerboard's inner corners — all at one instant.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::file::write_text;
use super::{
    CompiledScene, FacePlane, LaserEnvelope, LaserSighting, Pose, SceneError, SceneErrorKind,
    Shape, SurfaceId,
};
use scanrig_core::geometry::{RigCamera, Vec3};

/// The scene's truth at `time_s`, in the rig frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    pub time_s: f64,
    #[serde(rename = "surface")]
    pub surfaces: Vec<SurfaceTruth>,
    #[serde(rename = "corner")]
    pub corners: Vec<CornerTruth>,
    #[serde(rename = "checkerboard")]
    pub checkerboards: Vec<BoardTruth>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurfaceTruth {
    pub id: SurfaceId,
    pub name: String,
    /// `plane`, `rectangle`, `box`, `checkerboard` or `stand`.
    pub kind: String,
    /// Flat shapes: one; boxes and stands: six (none for an absent stand).
    pub faces: Vec<FacePlane>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CornerTruth {
    pub surface: SurfaceId,
    pub name: String,
    pub corner: u8,
    pub position_m: Vec3,
    /// Raw-image pixel, when the camera sees the corner.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pixel: Option<[f64; 2]>,
    /// How the laser sees the corner, when it does.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub laser: Option<LaserSighting>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoardTruth {
    pub surface: SurfaceId,
    pub name: String,
    pub pose: Pose,
    /// Row by row, as [`super::Checkerboard::inner_corners_m`].
    pub inner_corners_m: Vec<Vec3>,
}

impl GroundTruth {
    /// The truth of `scene` (compiled at `time_s`) as seen by `camera` and a laser with
    /// `envelope`.
    pub fn new(
        scene: &CompiledScene,
        camera: &RigCamera,
        envelope: &LaserEnvelope,
        time_s: f64,
    ) -> Self {
        let ids = (0u32..).map(SurfaceId);
        let surfaces = scene.scene().surfaces.iter().zip(ids.clone());
        let name_of = |id: SurfaceId| {
            scene
                .surface(id)
                .map(|s| s.name.clone())
                .unwrap_or_default()
        };
        GroundTruth {
            time_s,
            surfaces: surfaces
                .clone()
                .map(|(s, id)| SurfaceTruth {
                    id,
                    name: s.name.clone(),
                    kind: s.shape.kind_name().to_string(),
                    faces: scene.face_planes(id),
                })
                .collect(),
            corners: scene
                .box_corners()
                .into_iter()
                .map(|c| CornerTruth {
                    surface: c.surface,
                    name: name_of(c.surface),
                    corner: c.corner,
                    position_m: c.position_m,
                    pixel: scene.camera_sighting(camera, c.position_m),
                    laser: scene.laser_sighting(envelope, c.position_m),
                })
                .collect(),
            checkerboards: surfaces
                .filter_map(|(s, id)| match &s.shape {
                    Shape::Checkerboard(board) => Some(BoardTruth {
                        surface: id,
                        name: s.name.clone(),
                        pose: board.pose,
                        inner_corners_m: board.inner_corners_m(),
                    }),
                    _ => None,
                })
                .collect(),
        }
    }

    pub fn to_toml_string(&self) -> Result<String, SceneError> {
        let body = toml::to_string(self).map_err(SceneErrorKind::TomlWrite)?;
        Ok(format!(
            "# scanrig scene ground truth, rig frame (metres, radians, pixels).\n{body}"
        ))
    }

    pub fn from_toml_str(text: &str) -> Result<Self, SceneError> {
        toml::from_str(text).map_err(|e| {
            SceneErrorKind::Syntax {
                line: None,
                message: e.to_string(),
            }
            .into()
        })
    }

    pub fn save(&self, path: &Path) -> Result<(), SceneError> {
        write_text(path, &self.to_toml_string().map_err(|e| e.in_file(path))?)
    }
}
