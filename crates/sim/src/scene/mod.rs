//! The virtual rig's world: surfaces the laser ray-casts and the camera renders, their ground
//! truth, and a schedule that moves a checkerboard through calibration poses.
//!
//! * [`Scene`]: a list of [`Surface`]s (name, infrared reflectivity, [`Shape`]) and an
//!   optional [`TargetSchedule`]; [`Scene::load`] / [`Scene::save`] read and write the TOML
//!   format below; [`Scene::calibration_area`] is the default scene.
//! * Shapes: infinite [`Plane`]s, [`Rectangle`]s, posed [`BoxShape`]s with one colour per
//!   face, [`Checkerboard`]s and the [`Stand`] that carries one. Appearance is a [`Paint`]:
//!   a colour or a procedural [`Texture`].
//! * [`CompiledScene`]: a scene at one instant ([`Scene::compile_at`]), ready for ray
//!   casting: [`CompiledScene::nearest_hit`] gives distance, point, normal, surface id,
//!   colour and reflectivity; [`CompiledScene::distance_to_surface`] answers "how far is this
//!   point from surface k" and [`CompiledScene::closest_surface`] "which surface did this
//!   point come from".
//! * Ground truth: [`CompiledScene::visible_box_corners`] (corners both sensors see, the
//!   paper's calibration points) and [`GroundTruth`] (surfaces' face planes, box corners,
//!   checkerboard corners) to export beside a simulated recording.
//!
//! The scene frame is the rig frame: origin on the tilt axis, x forward, y left, z up. The
//! rig does not move, so nothing needs a world←rig transform.
//!
//! # Scene file (TOML, version 1)
//!
//! One `[[surface]]` per surface, in id order, each with `name`, `reflectivity` (0..=1) and
//! exactly one shape key: `plane`, `rectangle`, `box`, `checkerboard` or `stand`. Poses are
//! `{ position_m = [x, y, z], rpy_deg = [roll, pitch, yaw] }` (R = Rz·Ry·Rx);
//! `rpy_deg = [90, 0, -90]` turns a flat object to face the rig. Paint is `[r, g, b]` or a
//! texture table (`kind = "rings"` with `centre_m`, `period_m`, `colors`, or
//! `kind = "blocks"` with `cell_m`, `seed`, `colors`). Unknown keys are errors, and every
//! error names the field (`surface[2].box.size_m[1]`) and, where known, the line.
//!
#![doc = concat!("```toml\n", include_str!("example.toml"), "```")]

mod default;
mod error;
mod file;
mod paint;
mod pose;
mod schedule;
mod surface;
mod trace;
mod truth;
mod visibility;

pub use default::{
    FLOOR_Z_M, ROOM_CORNER_APEX_M, SCHEDULE_START_S, calibration_schedule, intrinsics_schedule,
};
pub use error::{SceneError, SceneErrorKind};
pub use file::SCENE_FORMAT_VERSION;
pub use paint::{Paint, Rgb, Texture};
pub(crate) use pose::Frame;
pub use pose::{FACING_RIG_RPY_DEG, Pose};
pub use schedule::{ScheduledPose, TargetSchedule};
pub use surface::{
    BOARD_DARK, BOARD_LIGHT, BoxShape, Checkerboard, Plane, Rectangle, Shape, Stand, Surface,
    SurfaceId,
};
pub use trace::{CompiledScene, FacePlane, Hit, MIN_HIT_DISTANCE_M, Ray};
pub use truth::{BoardTruth, CornerTruth, GroundTruth, SurfaceTruth};
pub use visibility::{BoxCorner, LaserEnvelope, LaserSighting, VisibleCorner};

/// Surfaces, and optionally a schedule that moves one of them over time.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene {
    /// In id order: surface k has [`SurfaceId`]`(k)`.
    pub surfaces: Vec<Surface>,
    pub schedule: Option<TargetSchedule>,
}

impl Scene {
    pub fn surface_id(&self, name: &str) -> Option<SurfaceId> {
        let index = self.surfaces.iter().position(|s| s.name == name)?;
        u32::try_from(index).ok().map(SurfaceId)
    }

    /// The scheduled target's pose at `t_s`: the schedule's pose while it runs, else the
    /// target's pose in the scene; `None` without a schedule (or a target that is not a
    /// checkerboard, which validation refuses).
    pub fn board_pose_at(&self, t_s: f64) -> Option<Pose> {
        let schedule = self.schedule.as_ref()?;
        schedule.pose_at(t_s).or_else(|| {
            self.surfaces.iter().find_map(|s| match &s.shape {
                Shape::Checkerboard(board) if s.name == schedule.target => Some(board.pose),
                _ => None,
            })
        })
    }

    /// The scene as it stands at `t_s`: the scheduled target moved to its pose then (if the
    /// schedule is running), and no schedule (a still scene).
    pub fn scene_at(&self, t_s: f64) -> Scene {
        let mut still = Scene {
            surfaces: self.surfaces.clone(),
            schedule: None,
        };
        if let Some(schedule) = &self.schedule
            && let Some(pose) = schedule.pose_at(t_s)
        {
            for surface in &mut still.surfaces {
                if let Shape::Checkerboard(board) = &mut surface.shape
                    && surface.name == schedule.target
                {
                    board.pose = pose;
                }
            }
        }
        still
    }

    /// [`Self::scene_at`] compiled for ray casting.
    pub fn compile_at(&self, t_s: f64) -> Result<CompiledScene, SceneError> {
        CompiledScene::new(&self.scene_at(t_s))
    }

    /// Checks every value and every reference between surfaces; errors name the field from
    /// the file's root (`surface[4].stand.under`, `schedule.pose[2].dwell_s`).
    pub fn validate(&self) -> Result<(), SceneError> {
        for (i, surface) in self.surfaces.iter().enumerate() {
            let at = format!("surface[{i}]");
            surface.validate().map_err(|e| e.within(&at))?;
            if self.surfaces[..i].iter().any(|s| s.name == surface.name) {
                return Err(SceneError::field(
                    format!("{at}.name"),
                    format!("`{}` is already the name of another surface", surface.name),
                ));
            }
            if let Shape::Stand(stand) = &surface.shape {
                self.check_is_checkerboard(&stand.under, &format!("{at}.stand.under"))?;
            }
        }
        if let Some(schedule) = &self.schedule {
            schedule.validate().map_err(|e| e.within("schedule"))?;
            self.check_is_checkerboard(&schedule.target, "schedule.target")?;
        }
        Ok(())
    }

    fn check_is_checkerboard(&self, name: &str, field: &str) -> Result<(), SceneError> {
        match self.surfaces.iter().find(|s| s.name == name) {
            Some(Surface {
                shape: Shape::Checkerboard(_),
                ..
            }) => Ok(()),
            Some(other) => Err(SceneError::field(
                field,
                format!(
                    "`{name}` is a {}, not a checkerboard",
                    other.shape.kind_name()
                ),
            )),
            None => Err(SceneError::field(
                field,
                format!("no surface is named `{name}`"),
            )),
        }
    }
}
