//! A time-interpolating transform buffer over a whole recording's `/tf` and `/tf_static`, as
//! tf2 keeps one, for the laser's pose at each ray's time.
//!
//! The frames form a tree: each child has one parent. A lookup of `target`←`source` at time t
//! walks both frames up to their common ancestor and composes the edges on the way, each one
//! at t: a static edge as it is, a moving one interpolated between the two messages around t
//! (rotation by slerp, translation linearly). Outside a moving edge's messages, or across a
//! gap between two of them longer than the buffer's limit, the lookup is refused
//! ([`TfError::Extrapolation`]): a pose is never extrapolated.

use std::collections::BTreeMap;

use nalgebra::{Quaternion, Translation3, UnitQuaternion};

use scanrig_core::rig::RigidTransform;
use scanrig_log::msg::geometry_msgs::TransformStamped;

/// Why a lookup has no answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TfError {
    #[error(
        "no chain of transforms connects {target_frame} and {source_frame} (frames on record: {})",
        known.join(", ")
    )]
    NeverConnects {
        target_frame: String,
        source_frame: String,
        known: Vec<String>,
    },
    #[error(
        "{parent} → {child} at {t_ns} ns: would extrapolate (its messages span {first_ns}..{last_ns} ns{})",
        if *gap { " with a gap there" } else { "" }
    )]
    Extrapolation {
        parent: String,
        child: String,
        t_ns: i64,
        first_ns: i64,
        last_ns: i64,
        /// Inside the span, across a gap longer than the buffer interpolates over.
        gap: bool,
    },
}

/// One edge of the tree: the child's pose in its parent, T_parent←child.
#[derive(Debug, Clone)]
struct Edge {
    parent: String,
    /// From `/tf_static`: valid at every time.
    fixed: Option<Isometry>,
    /// From `/tf`, sorted by time, one per stamp.
    moving: Vec<(i64, Isometry)>,
}

type Isometry = nalgebra::Isometry3<f64>;

/// Every transform of a recording, by child frame; see the module docs.
#[derive(Debug, Clone, Default)]
pub struct TransformBuffer {
    edges: BTreeMap<String, Edge>,
    max_gap_ns: i64,
}

impl TransformBuffer {
    /// An empty buffer that interpolates a moving edge over gaps up to `max_gap_s`.
    pub fn new(max_gap_s: f64) -> Self {
        TransformBuffer {
            edges: BTreeMap::new(),
            max_gap_ns: (max_gap_s * 1e9).round() as i64,
        }
    }

    /// Adds `/tf` (`fixed: false`) or `/tf_static` (`fixed: true`) transforms. A frame's
    /// parent is the first one it was given; transforms naming another parent for it are
    /// skipped (tf2 would re-parent it, which one recording never needs).
    pub fn insert(&mut self, transforms: &[TransformStamped], fixed: bool) {
        for t in transforms {
            let parent = t.header.frame_id.trim_start_matches('/').to_owned();
            let child = t.child_frame_id.trim_start_matches('/').to_owned();
            let edge = self.edges.entry(child).or_insert_with(|| Edge {
                parent: parent.clone(),
                fixed: None,
                moving: Vec::new(),
            });
            if edge.parent != parent {
                continue;
            }
            let pose = isometry(&t.transform);
            if fixed {
                edge.fixed = Some(pose);
            } else {
                edge.moving.push((t.header.stamp.as_nanos(), pose));
            }
        }
    }

    /// Sorts the moving edges; call once after the last [`Self::insert`].
    pub fn seal(&mut self) {
        for edge in self.edges.values_mut() {
            edge.moving.sort_by_key(|&(t, _)| t);
            edge.moving.dedup_by_key(|&mut (t, _)| t);
        }
    }

    /// The edges (child, parent) from `frame` up to the root, nearest first.
    fn up(&self, frame: &str) -> Vec<(&str, &Edge)> {
        let mut chain = Vec::new();
        let mut at = frame;
        while let Some((child, edge)) = self.edges.get_key_value(at) {
            if chain.iter().any(|&(c, _)| c == child.as_str()) {
                break; // a cycle in bad data: stop at the repeat
            }
            chain.push((child.as_str(), edge));
            at = &edge.parent;
        }
        chain
    }

    /// The edges from `source` up to the common ancestor, and from `target` up to it; an
    /// error when the two never meet.
    fn chain(&self, target: &str, source: &str) -> Result<[Vec<(&str, &Edge)>; 2], TfError> {
        let roots = |frame: &str| -> Vec<String> {
            let mut frames = vec![frame.to_owned()];
            frames.extend(self.up(frame).iter().map(|(_, e)| e.parent.clone()));
            frames
        };
        let (from_source, from_target) = (roots(source), roots(target));
        let Some((s, t)) = from_source
            .iter()
            .enumerate()
            .find_map(|(i, f)| from_target.iter().position(|g| g == f).map(|j| (i, j)))
        else {
            return Err(TfError::NeverConnects {
                target_frame: target.into(),
                source_frame: source.into(),
                known: self.frames(),
            });
        };
        let mut up_source = self.up(source);
        up_source.truncate(s);
        let mut up_target = self.up(target);
        up_target.truncate(t);
        Ok([up_source, up_target])
    }

    /// The top of `frame`'s tree: the frame it hangs from through every parent.
    pub fn root_of(&self, frame: &str) -> String {
        self.up(frame)
            .last()
            .map_or_else(|| frame.to_owned(), |(_, e)| e.parent.clone())
    }

    /// Whether `target` and `source` are linked by some chain (at some time).
    pub fn connects(&self, target: &str, source: &str) -> Result<(), TfError> {
        self.chain(target, source).map(|_| ())
    }

    /// Every frame on record, sorted.
    pub fn frames(&self) -> Vec<String> {
        let mut frames: Vec<String> = self.edges.keys().cloned().collect();
        frames.extend(self.edges.values().map(|e| e.parent.clone()));
        frames.sort();
        frames.dedup();
        frames
    }

    /// The stamps of the moving edges between `target` and `source`, sorted: the instants at
    /// which the chain's motion is on record.
    pub fn moving_stamps(&self, target: &str, source: &str) -> Result<Vec<i64>, TfError> {
        let [a, b] = self.chain(target, source)?;
        let mut stamps: Vec<i64> = a
            .iter()
            .chain(&b)
            .flat_map(|(_, e)| e.moving.iter().map(|&(t, _)| t))
            .collect();
        stamps.sort_unstable();
        stamps.dedup();
        Ok(stamps)
    }

    /// T_target←source at `t_ns`: maps `source` coordinates into `target`.
    pub fn lookup(&self, target: &str, source: &str, t_ns: i64) -> Result<RigidTransform, TfError> {
        let [up_source, up_target] = self.chain(target, source)?;
        let compose = |chain: &[(&str, &Edge)]| -> Result<Isometry, TfError> {
            chain
                .iter()
                .try_fold(Isometry::identity(), |acc, (child, edge)| {
                    Ok(self.edge_at(child, edge, t_ns)? * acc)
                })
        };
        let ancestor_from_source = compose(&up_source)?;
        let ancestor_from_target = compose(&up_target)?;
        let pose = ancestor_from_target.inverse() * ancestor_from_source;
        let q = pose.rotation.quaternion();
        Ok(RigidTransform {
            rotation_xyzw: [q.i, q.j, q.k, q.w],
            translation_m: pose.translation.vector.into(),
        })
    }

    fn edge_at(&self, child: &str, edge: &Edge, t_ns: i64) -> Result<Isometry, TfError> {
        if let Some(fixed) = edge.fixed {
            return Ok(fixed);
        }
        let refuse = |gap| {
            let span = |i: usize| edge.moving.get(i).map_or(0, |&(t, _)| t);
            TfError::Extrapolation {
                parent: edge.parent.clone(),
                child: child.into(),
                t_ns,
                first_ns: span(0),
                last_ns: span(edge.moving.len().saturating_sub(1)),
                gap,
            }
        };
        let after = edge.moving.partition_point(|&(t, _)| t <= t_ns);
        let before = after.checked_sub(1).ok_or_else(|| refuse(false))?;
        let (t0, p0) = edge.moving[before];
        if t0 == t_ns {
            return Ok(p0);
        }
        let (t1, p1) = *edge.moving.get(after).ok_or_else(|| refuse(false))?;
        if t1 - t0 > self.max_gap_ns {
            return Err(refuse(true));
        }
        let s = (t_ns - t0) as f64 / (t1 - t0) as f64;
        let rotation = p0.rotation.slerp(&p1.rotation, s);
        let translation = p0.translation.vector.lerp(&p1.translation.vector, s);
        Ok(Isometry::from_parts(
            Translation3::from(translation),
            rotation,
        ))
    }
}

fn isometry(t: &scanrig_log::msg::geometry_msgs::Transform) -> Isometry {
    let (q, v) = (t.rotation, t.translation);
    Isometry::from_parts(
        Translation3::new(v.x, v.y, v.z),
        UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use scanrig_log::msg::geometry_msgs::{Quaternion as Q, Transform, Vector3};
    use scanrig_log::msg::std_msgs::Header;

    fn stamped(parent: &str, child: &str, t_ns: i64, yaw: f64, x: f64) -> TransformStamped {
        let (s, c) = (0.5 * yaw).sin_cos();
        TransformStamped {
            header: Header::new(t_ns, parent),
            child_frame_id: child.into(),
            transform: Transform {
                translation: Vector3 { x, y: 0.0, z: 0.0 },
                rotation: Q {
                    x: 0.0,
                    y: 0.0,
                    z: s,
                    w: c,
                },
            },
        }
    }

    fn buffer() -> TransformBuffer {
        let mut b = TransformBuffer::new(0.5);
        b.insert(&[stamped("base_link", "mount", 0, 0.0, 1.0)], true);
        b.insert(
            &[
                stamped("mount", "laser", 0, 0.0, 0.0),
                stamped("mount", "laser", 100_000_000, 0.2, 0.1),
            ],
            false,
        );
        b.insert(&[stamped("base_link", "camera", 0, 0.0, -1.0)], true);
        b.seal();
        b
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    #[test]
    fn chains_compose_and_moving_edges_interpolate() {
        let b = buffer();
        let at = |t| b.lookup("base_link", "laser", t).expect("inside");
        // Halfway: yaw 0.1 rad, 0.05 m along mount x, mount 1 m along base_link x.
        let p = at(50_000_000).apply([1.0, 0.0, 0.0]);
        assert!(
            close(p, [1.05 + 0.1_f64.cos(), 0.1_f64.sin(), 0.0]),
            "{p:?}"
        );
        // Across the tree: camera is 2 m behind the mount's origin.
        let q = b
            .lookup("camera", "laser", 0)
            .expect("inside")
            .apply([0.0; 3]);
        assert!(close(q, [2.0, 0.0, 0.0]), "{q:?}");
        assert_eq!(
            b.moving_stamps("camera", "laser").expect("linked"),
            [0, 100_000_000]
        );
    }

    #[test]
    fn extrapolation_and_unconnected_frames_are_refused() {
        let mut b = buffer();
        let late = b.lookup("base_link", "laser", 100_000_001);
        assert!(
            matches!(&late, Err(TfError::Extrapolation { child, gap: false, .. }) if child == "laser"),
            "{late:?}"
        );
        assert!(b.lookup("base_link", "laser", -1).is_err());
        b.insert(&[stamped("map", "odom", 0, 0.0, 0.0)], true);
        let e = b.lookup("base_link", "odom", 0).expect_err("two trees");
        assert!(
            e.to_string().contains("no chain of transforms connects"),
            "{e}"
        );
        let mut gappy = TransformBuffer::new(0.05);
        gappy.insert(
            &[
                stamped("a", "b", 0, 0.0, 0.0),
                stamped("a", "b", 100_000_000, 0.0, 0.0),
            ],
            false,
        );
        gappy.seal();
        assert!(matches!(
            gappy.lookup("a", "b", 50_000_000),
            Err(TfError::Extrapolation { gap: true, .. })
        ));
    }
}
