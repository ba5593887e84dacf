//! [`StaticFrameCache`]: renders a scene only when it changed. The virtual rig's scene moves
//! only by its target schedule, which holds the board still between jumps, so most
//! consecutive frames see the same scene: the cache keeps the last clean image and the
//! sensor adds fresh noise to it. That is what lets load tests run two 752×480 cameras at
//! 60 fps on two cores.
//!
//! Rendering has no motion blur (an exposure is an instant), so the image at t depends only
//! on the scene at t: it can be reused exactly when the scheduled target's pose at t equals
//! the pose it was rendered with ([`Scene::board_pose_at`]; a scene without a schedule
//! never changes).

use std::sync::Arc;

use crate::scene::{Pose, Scene};

use super::{CleanImage, Renderer, SimCameraError};

/// The last clean image of a scene, and when to render a new one.
#[derive(Debug, Clone)]
pub struct StaticFrameCache {
    scene: Scene,
    renderer: Renderer,
    last: Option<Cached>,
    renders: u64,
    reuses: u64,
}

#[derive(Debug, Clone)]
struct Cached {
    /// The target's pose the image was rendered with (`None`: no schedule).
    target_pose: Option<Pose>,
    image: Arc<CleanImage>,
}

impl StaticFrameCache {
    pub fn new(scene: Scene, renderer: Renderer) -> Self {
        StaticFrameCache {
            scene,
            renderer,
            last: None,
            renders: 0,
            reuses: 0,
        }
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The clean image of the scene at `t_s`: the last one if the scene has not moved since,
    /// else a new render.
    pub fn clean_at(&mut self, t_s: f64) -> Result<Arc<CleanImage>, SimCameraError> {
        let target_pose = self.scene.board_pose_at(t_s);
        if let Some(last) = &self.last
            && last.target_pose == target_pose
        {
            self.reuses += 1;
            return Ok(Arc::clone(&last.image));
        }
        let compiled = self
            .scene
            .compile_at(t_s)
            .map_err(|source| SimCameraError::Scene {
                time_s: t_s,
                source,
            })?;
        let image = Arc::new(self.renderer.render(&compiled));
        self.renders += 1;
        self.last = Some(Cached {
            target_pose,
            image: Arc::clone(&image),
        });
        Ok(image)
    }

    /// Images rendered so far.
    pub fn renders(&self) -> u64 {
        self.renders
    }

    /// Images served from the cache so far.
    pub fn reuses(&self) -> u64 {
        self.reuses
    }
}
