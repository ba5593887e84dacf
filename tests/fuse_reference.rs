//! Fusion's outputs are pinned bit for bit: colours, counts, frame choice, guard radius, the
//! dense and the sparse depth map of sweeps of the virtual rig, against the SHA-256 digests
//! in `tests/fixtures/fusion_reference.json`. The digests were taken of the straightforward
//! per-triangle fusion (one atomic z-buffer, every projection through `geometry`) of commit
//! 3a80bf5, so the tiled fusion is held to its outputs: speed work may change how fusion
//! computes, never what it computes.
//!
//! The sweeps are ray-cast through the virtual rig's scenes with URG range noise and the
//! frames rendered by its camera, so they are the same on every run (a real-time recording
//! through the emulators is not, and could not be compared bit for bit).

mod fuse_support;

use std::collections::BTreeMap;
use std::path::PathBuf;

use fuse_support::*;
use image::RgbImage;
use scanrig::fuse::{
    DepthMap, FramePolicy, FuseOptions, Fusion, Projector, TimedFrame, dense_depth_map, fuse_sweep,
    sparse_depth_map,
};
use scanrig_core::digest::sha256_hex;
use scanrig_core::geometry::RigCamera;
use scanrig_sim::camera::{SimCamera, SimCameraConfig};
use scanrig_sim::rig::TrueRig;
use scanrig_sim::scene::Scene;
use scanrig_sweep::OrganizedSweep;

/// Every output of one case, each serialised little-endian: all fields of [`Fusion`], then
/// the depth maps of [`dense_depth_map`] and [`sparse_depth_map`] alone.
fn outputs(
    fusion: &Fusion,
    dense: &DepthMap,
    sparse: &DepthMap,
) -> BTreeMap<&'static str, Vec<u8>> {
    let colours = fusion
        .colours
        .iter()
        .flat_map(|c| c.map_or([0; 4], |[r, g, b]| [1, r, g, b]))
        .collect();
    let c = fusion.counts;
    let counts = [
        c.points,
        c.coloured,
        c.occluded,
        c.outside_image,
        c.no_frame,
    ]
    .iter()
    .flat_map(|&n| (n as u64).to_le_bytes())
    .collect();
    let frames = fusion
        .frames
        .per_row
        .iter()
        .flat_map(|row| row.map_or(-1i64, |i| i as i64).to_le_bytes())
        .collect();
    let map = |m: &DepthMap| -> Vec<u8> {
        let size = [m.width, m.height].into_iter().flat_map(u32::to_le_bytes);
        size.chain(m.depth_m.iter().flat_map(|d| d.to_bits().to_le_bytes()))
            .collect()
    };
    BTreeMap::from([
        ("colours", colours),
        ("counts", counts),
        ("frames", frames),
        (
            "guard_radius_px",
            fusion.silhouette_radius_px.to_le_bytes().to_vec(),
        ),
        ("depth", map(&fusion.depth)),
        ("sparse_depth", map(&fusion.sparse_depth)),
        ("dense_depth_map", map(dense)),
        ("sparse_depth_map", map(sparse)),
    ])
}

/// The reference digests: per case, the SHA-256 of each output.
fn reference() -> serde_json::Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(REFERENCE);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("JSON")
}

const REFERENCE: &str = "tests/fixtures/fusion_reference.json";

/// Fuses `sweep` and compares the digest of every output with the reference's, naming each
/// output that differs.
fn assert_same_as_reference(
    name: &str,
    sweep: &OrganizedSweep,
    frames: &[TimedFrame],
    projector: &Projector,
    options: &FuseOptions,
) {
    let fusion = fuse_sweep(sweep, frames, projector, options).expect("fuses");
    let dense = dense_depth_map(sweep, projector, &options.mesh).expect("dense");
    let sparse = sparse_depth_map(sweep, projector).expect("sparse");
    let got: BTreeMap<&str, String> = outputs(&fusion, &dense, &sparse)
        .into_iter()
        .map(|(k, bytes)| (k, sha256_hex(&bytes)))
        .collect();
    let reference = reference();
    let want = &reference[name];
    let differing: Vec<&str> = got
        .iter()
        .filter(|(k, digest)| want[**k].as_str() != Some(digest.as_str()))
        .map(|(k, _)| *k)
        .collect();
    assert!(
        differing.is_empty(),
        "{name}: {differing:?} differ from {REFERENCE} (counts {:?}, guard {} px)",
        fusion.counts,
        fusion.silhouette_radius_px
    );
    println!(
        "{name}: all {} outputs identical; counts {:?}, guard {} px, {} dense pixels",
        got.len(),
        fusion.counts,
        fusion.silhouette_radius_px,
        fusion.depth.known_pixels()
    );
}

fn one_frame(image: &RgbImage) -> [TimedFrame<'_>; 1] {
    [TimedFrame {
        stamp_ns: 1_000_000_000,
        image,
    }]
}

#[test]
fn the_calibration_area_sweep_fuses_bit_for_bit_as_the_reference() {
    let (camera, mechanics) = nominal_rig();
    let scene = Scene::calibration_area();
    let compiled = scene.compile_at(0.0).expect("scene");
    let image = render(&scene, camera);
    let sweep = laser_sweep(&compiled, &mechanics, [-0.35, 0.25], 80, Some(3), 0).sweep;
    assert_same_as_reference(
        "calibration_area",
        &sweep,
        &one_frame(&image),
        &Projector::Camera(camera),
        &FuseOptions::default(),
    );
}

#[test]
fn the_true_rigs_camera_on_a_noisy_frame_fuses_bit_for_bit_as_the_reference() {
    // The simulator's true rig: a rotated camera, its own lens, sensor noise.
    let rig = TrueRig::default();
    let calibration = rig.calibration();
    let camera = RigCamera::from_calibration(&calibration);
    let scene = occluder_scene();
    let compiled = scene.compile_at(0.0).expect("scene");
    let mut config = SimCameraConfig::new(camera);
    config.seed = 11;
    let mut sim = SimCamera::new(&config, scene).expect("camera");
    let frame = sim.frame(0).expect("frame");
    let image = RgbImage::from_raw(frame.width, frame.height, frame.data).expect("rgb8");
    let sweep = laser_sweep(&compiled, &rig.mechanics(), [-0.4, 0.3], 96, Some(5), 0).sweep;
    assert_same_as_reference(
        "true_rig_occluder",
        &sweep,
        &one_frame(&image),
        &Projector::Camera(camera),
        &FuseOptions::default(),
    );
}

#[test]
fn per_scan_frames_and_a_fixed_guard_fuse_bit_for_bit_as_the_reference() {
    let (camera, mechanics) = nominal_rig();
    let scene = occluder_scene();
    let compiled = scene.compile_at(0.0).expect("scene");
    let image = render(&scene, camera);
    let black = RgbImage::new(camera.model.width, camera.model.height);
    let sweep = laser_sweep(&compiled, &mechanics, [-0.35, 0.25], 80, None, 0).sweep;
    let frames = [
        TimedFrame {
            stamp_ns: 0,
            image: &image,
        },
        TimedFrame {
            stamp_ns: 1_500_000_000,
            image: &black,
        },
    ];
    let mut options = FuseOptions {
        frame_policy: FramePolicy::PerScan,
        max_frame_gap_ns: Some(600_000_000),
        ..FuseOptions::default()
    };
    options.occlusion.silhouette_radius_px = Some(2);
    assert_same_as_reference(
        "per_scan_guard_2",
        &sweep,
        &frames,
        &Projector::Camera(camera),
        &options,
    );
}

#[test]
fn the_paper_model_fuses_bit_for_bit_as_the_reference() {
    let (camera, mechanics) = nominal_rig();
    let m = camera.model;
    let (paper, pinhole) = paper_model_of(camera);
    let scene = occluder_scene();
    let compiled = scene.compile_at(0.0).expect("scene");
    let image = render(&scene, pinhole);
    let sweep = laser_sweep(&compiled, &mechanics, [-0.35, 0.25], 80, Some(9), 0).sweep;
    let projector = Projector::Paper {
        model: paper,
        width: m.width,
        height: m.height,
    };
    assert_same_as_reference(
        "paper_model",
        &sweep,
        &one_frame(&image),
        &projector,
        &FuseOptions::default(),
    );
}
