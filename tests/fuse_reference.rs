//! Fusion's outputs held to those of the straightforward fusion, within float rounding:
//! colours, counts, frame choice, guard radius, the dense and the sparse depth map of
//! sweeps of the virtual rig, against the outputs saved in `tests/fixtures/fusion_reference.zst`.
//!
//! The saved outputs are those of the per-triangle f64 fusion (one atomic z-buffer, every
//! projection through `geometry`); the banded f64 fusion that followed reproduced them to
//! the bit. Fusion may compute in f32 and in any order, so a depth may move by rounding,
//! and a pixel centre or a return within rounding of a threshold (a triangle's edge, a
//! pixel's rounding boundary, the occlusion tolerance) may fall on its other side; what is
//! allowed, and why it is enough, is in `docs/decisions.md` ("Fusion and outputs"). Every
//! difference found is printed.
//!
//! The sweeps are ray-cast through the virtual rig's scenes with URG range noise and the
//! frames rendered by its camera, so they are the same on every run (a real-time recording
//! through the emulators is not).

mod fuse_support;
#[path = "fuse_support/saved.rs"]
mod saved;

use std::path::PathBuf;

use fuse_support::*;
use image::RgbImage;
use saved::SavedOutputs;
use scanrig::fuse::{
    DepthMap, FramePolicy, FuseOptions, Fusion, Projector, TimedFrame, dense_depth_map, fuse_sweep,
    sparse_depth_map,
};
use scanrig_core::geometry::RigCamera;
use scanrig_sim::camera::{SimCamera, SimCameraConfig};
use scanrig_sim::rig::TrueRig;
use scanrig_sim::scene::Scene;
use scanrig_sweep::OrganizedSweep;

const SAVED: &str = "tests/fixtures/fusion_reference.zst";

/// Largest relative difference between depths known in both maps: the saved depths are
/// rounded to 2⁻²⁰ of themselves ([`saved::KEPT_MANTISSA_BITS`]), and a depth interpolated
/// in other arithmetic or order moves by a few f32 ulps (~1e-7 each).
const DEPTH_RELATIVE: f64 = 1e-5;
/// Largest share of a map's known pixels whose known/unknown state may differ: pixel
/// centres within rounding of a triangle's edge, the guard's threshold or a rounding
/// boundary of the sparse splat. Each must lie on the saved map's known/unknown border.
const STATE_FLIP_FRACTION: f64 = 5e-4;
/// Largest share of the returns that may be coloured in one fusion and not in the other:
/// returns within rounding of the occlusion tolerance or of the z-buffer's edge.
const COLOUR_FLIP_FRACTION: f64 = 1e-3;
/// Largest difference of a colour channel of a return coloured in both.
const COLOUR_LEVELS: i16 = 1;

/// Every output of one case: all fields of [`Fusion`], and the depth maps of
/// [`dense_depth_map`] and [`sparse_depth_map`] alone.
struct Outputs {
    fusion: Fusion,
    dense: DepthMap,
    sparse: DepthMap,
}

fn fuse(
    sweep: &OrganizedSweep,
    frames: &[TimedFrame],
    projector: &Projector,
    options: &FuseOptions,
) -> Outputs {
    Outputs {
        fusion: fuse_sweep(sweep, frames, projector, options).expect("fuses"),
        dense: dense_depth_map(sweep, projector, &options.mesh).expect("dense"),
        sparse: sparse_depth_map(sweep, projector).expect("sparse"),
    }
}

/// A colour as a word: 0 for none, 0x01RRGGBB for (r, g, b).
fn colour_word(colour: Option<[u8; 3]>) -> u32 {
    colour.map_or(0, |[r, g, b]| u32::from_be_bytes([1, r, g, b]))
}

fn colour_of(word: u32) -> Option<[u8; 3]> {
    let [flag, r, g, b] = word.to_be_bytes();
    (flag == 1).then_some([r, g, b])
}

fn count_words(fusion: &Fusion) -> Vec<u32> {
    let c = fusion.counts;
    [
        c.points,
        c.coloured,
        c.occluded,
        c.outside_image,
        c.no_frame,
    ]
    .map(|n| u32::try_from(n).expect("counts fit u32"))
    .to_vec()
}

fn frame_words(fusion: &Fusion) -> Vec<u32> {
    let word = |row: &Option<usize>| row.map_or(u32::MAX, |i| i as u32);
    fusion.frames.per_row.iter().map(word).collect()
}

fn save(case: &str, outputs: &Outputs, saved: &mut SavedOutputs) {
    let name = |field: &str| format!("{case}/{field}");
    let fusion = &outputs.fusion;
    let colours = fusion.colours.iter().copied().map(colour_word).collect();
    saved.insert(&name("colours"), colours);
    saved.insert(&name("counts"), count_words(fusion));
    saved.insert(&name("frames"), frame_words(fusion));
    saved.insert(&name("guard_radius_px"), vec![fusion.silhouette_radius_px]);
    // The fusion's depth map is the dense one with the guard's pixels made unknown: kept
    // as those pixels, which halves the file.
    let (dense, depth) = (&outputs.dense.depth_m, &fusion.depth.depth_m);
    assert_eq!(dense.len(), depth.len(), "{case}: the depth maps' sizes");
    let mut cleared = Vec::new();
    for (i, (&d, &c)) in dense.iter().zip(depth).enumerate() {
        if d.is_finite() && c.is_nan() {
            cleared.push(i as u32);
        } else {
            assert_eq!(
                d.to_bits(),
                c.to_bits(),
                "{case}: depth differs from dense at {i}"
            );
        }
    }
    saved.insert(&name("depth_cleared_by_the_guard"), cleared);
    saved.insert_map(&name("dense_depth_map"), &outputs.dense);
    // The fusion's sparse map and sparse_depth_map's are one map.
    saved.insert_map(&name("sparse_depth"), &outputs.sparse);
}

fn saved_outputs() -> SavedOutputs {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(SAVED);
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    SavedOutputs::decode(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// How a depth map differs from its saved one.
#[derive(Debug, Default)]
struct MapDifference {
    known_in_both: usize,
    largest_relative: f64,
    /// Pixels known in one map and unknown in the other, and those of them that are not on
    /// the saved map's known/unknown border.
    state_flips: usize,
    flips_off_the_border: Vec<[u32; 2]>,
    saved_known: usize,
}

fn compare_maps(got: &DepthMap, saved: &DepthMap) -> Result<MapDifference, String> {
    if (got.width, got.height) != (saved.width, saved.height) {
        return Err(format!(
            "{}×{}, saved {}×{}",
            got.width, got.height, saved.width, saved.height
        ));
    }
    let (w, h) = (saved.width as i64, saved.height as i64);
    let known = |x: i64, y: i64| {
        (0..w).contains(&x)
            && (0..h).contains(&y)
            && saved.depth_m[(y * w + x) as usize].is_finite()
    };
    let on_border = |x: i64, y: i64| {
        let here = known(x, y);
        (-1..=1).any(|dy| (-1..=1).any(|dx| known(x + dx, y + dy) != here))
    };
    let mut diff = MapDifference::default();
    for (i, (&g, &s)) in got.depth_m.iter().zip(&saved.depth_m).enumerate() {
        let (x, y) = (i as i64 % w, i as i64 / w);
        diff.saved_known += usize::from(s.is_finite());
        match (g.is_finite(), s.is_finite()) {
            (true, true) => {
                diff.known_in_both += 1;
                let relative = (f64::from(g) - f64::from(s)).abs() / f64::from(s).abs();
                diff.largest_relative = diff.largest_relative.max(relative);
            }
            (false, false) => {}
            _ => {
                diff.state_flips += 1;
                if !on_border(x, y) {
                    diff.flips_off_the_border.push([x as u32, y as u32]);
                }
            }
        }
    }
    Ok(diff)
}

/// The saved depth map `field` of `case`; the fusion's `depth` is rebuilt from the dense
/// map and the pixels the guard cleared.
fn saved_map(case: &str, field: &str, saved: &SavedOutputs) -> Result<DepthMap, String> {
    if field != "depth" {
        return saved.map(&format!("{case}/{field}"));
    }
    let mut map = saved.map(&format!("{case}/dense_depth_map"))?;
    for &i in saved.words(&format!("{case}/depth_cleared_by_the_guard"))? {
        let cell = map
            .depth_m
            .get_mut(i as usize)
            .ok_or_else(|| format!("{case}: cleared pixel {i} is off the map"))?;
        *cell = f32::NAN;
    }
    Ok(map)
}

/// The failures of one depth map against the tolerances, with its differences printed.
fn check_map(case: &str, field: &str, got: &DepthMap, saved: &SavedOutputs) -> Vec<String> {
    let saved_map = match saved_map(case, field, saved) {
        Ok(map) => map,
        Err(e) => return vec![e],
    };
    let diff = match compare_maps(got, &saved_map) {
        Ok(diff) => diff,
        Err(e) => return vec![format!("{field}: {e}")],
    };
    let allowed_flips = (STATE_FLIP_FRACTION * diff.saved_known as f64).floor() as usize;
    println!(
        "{case} {field}: {} pixels known in both, largest relative difference {:.2e}; \
         {} known in one map only (at most {allowed_flips} allowed), {} of them off the border",
        diff.known_in_both,
        diff.largest_relative,
        diff.state_flips,
        diff.flips_off_the_border.len(),
    );
    let mut failures = Vec::new();
    if diff.largest_relative > DEPTH_RELATIVE {
        failures.push(format!(
            "{field}: depths differ by {:.2e} relative, more than {DEPTH_RELATIVE:.0e}",
            diff.largest_relative
        ));
    }
    if diff.state_flips > allowed_flips {
        failures.push(format!(
            "{field}: {} pixels known in one map only, more than {allowed_flips}",
            diff.state_flips
        ));
    }
    if let Some(first) = diff.flips_off_the_border.first() {
        failures.push(format!(
            "{field}: {} pixels known in one map only away from any known/unknown border, \
             the first at {first:?}",
            diff.flips_off_the_border.len()
        ));
    }
    failures
}

/// The failures of the colours and counts against the tolerances, with the differences
/// printed.
fn check_colours(case: &str, fusion: &Fusion, saved: &SavedOutputs) -> Vec<String> {
    let (colours, counts) = match (
        saved.words(&format!("{case}/colours")),
        saved.words(&format!("{case}/counts")),
    ) {
        (Ok(colours), Ok(counts)) => (colours, counts),
        (Err(e), _) | (_, Err(e)) => return vec![e],
    };
    let mut failures = Vec::new();
    if colours.len() != fusion.colours.len() {
        return vec![format!(
            "{} colours, saved {}",
            fusion.colours.len(),
            colours.len()
        )];
    }
    let (mut flips, mut shifted, mut largest_shift) = (0usize, 0usize, 0i16);
    for (got, &word) in fusion.colours.iter().zip(colours) {
        match (got, colour_of(word)) {
            (Some(a), Some(b)) => {
                let shift = (0..3)
                    .map(|c| (i16::from(a[c]) - i16::from(b[c])).abs())
                    .max()
                    .unwrap_or(0);
                shifted += usize::from(shift > 0);
                largest_shift = largest_shift.max(shift);
            }
            (None, None) => {}
            _ => flips += 1,
        }
    }
    let got_counts = count_words(fusion);
    let points = counts.first().copied().unwrap_or(0) as usize;
    let allowed_flips = (COLOUR_FLIP_FRACTION * points as f64).floor() as usize;
    println!(
        "{case} colours: {flips} returns coloured in one fusion only (at most {allowed_flips} \
         allowed), {shifted} coloured differently (by at most {largest_shift} levels); counts \
         {got_counts:?}, saved {counts:?}"
    );
    if flips > allowed_flips {
        failures.push(format!(
            "colours: {flips} returns coloured in one fusion only, more than {allowed_flips}"
        ));
    }
    if largest_shift > COLOUR_LEVELS {
        failures.push(format!(
            "colours: a channel differs by {largest_shift} levels, more than {COLOUR_LEVELS}"
        ));
    }
    // points and no_frame do not depend on the arithmetic; coloured, occluded and
    // outside_image move only with the flips.
    let same_by_definition = [0, 4].iter().all(|&k| got_counts.get(k) == counts.get(k));
    let within_flips = got_counts
        .iter()
        .zip(counts)
        .all(|(&a, &b)| a.abs_diff(b) as usize <= flips);
    if got_counts.len() != counts.len() || !same_by_definition || !within_flips {
        failures.push(format!(
            "counts {got_counts:?} differ from the saved {counts:?} beyond the {flips} flips"
        ));
    }
    failures
}

/// Compares every output of `case` with the saved ones, naming each that is out of
/// tolerance.
fn assert_within_rounding_of_saved(case: &str, outputs: &Outputs) {
    let saved = saved_outputs();
    let fusion = &outputs.fusion;
    let mut failures = check_colours(case, fusion, &saved);
    let exact = [
        ("frames", frame_words(fusion)),
        ("guard_radius_px", vec![fusion.silhouette_radius_px]),
    ];
    for (field, got) in exact {
        match saved.words(&format!("{case}/{field}")) {
            Ok(want) if want == got.as_slice() => {}
            Ok(want) => failures.push(format!("{field}: {got:?}, saved {want:?}")),
            Err(e) => failures.push(e),
        }
    }
    // The fusion's sparse map and sparse_depth_map's are held to the one saved.
    let maps = [
        (&fusion.depth, "depth"),
        (&outputs.dense, "dense_depth_map"),
        (&fusion.sparse_depth, "sparse_depth"),
        (&outputs.sparse, "sparse_depth"),
    ];
    for (got, saved_field) in maps {
        failures.extend(check_map(case, saved_field, got, &saved));
    }
    assert!(
        failures.is_empty(),
        "{case} against {SAVED}:\n{}",
        failures.join("\n")
    );
}

fn one_frame(image: &RgbImage) -> [TimedFrame<'_>; 1] {
    [TimedFrame {
        stamp_ns: 1_000_000_000,
        image,
    }]
}

fn calibration_area() -> Outputs {
    let (camera, mechanics) = nominal_rig();
    let scene = Scene::calibration_area();
    let compiled = scene.compile_at(0.0).expect("scene");
    let image = render(&scene, camera);
    let sweep = laser_sweep(&compiled, &mechanics, [-0.35, 0.25], 80, Some(3), 0).sweep;
    fuse(
        &sweep,
        &one_frame(&image),
        &Projector::Camera(camera),
        &FuseOptions::default(),
    )
}

/// The simulator's true rig: a rotated camera, its own lens, sensor noise.
fn true_rig_occluder() -> Outputs {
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
    fuse(
        &sweep,
        &one_frame(&image),
        &Projector::Camera(camera),
        &FuseOptions::default(),
    )
}

fn per_scan_guard_2() -> Outputs {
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
    fuse(&sweep, &frames, &Projector::Camera(camera), &options)
}

fn paper_model() -> Outputs {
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
    fuse(
        &sweep,
        &one_frame(&image),
        &projector,
        &FuseOptions::default(),
    )
}

#[test]
fn the_calibration_area_sweep_fuses_as_the_saved_outputs() {
    assert_within_rounding_of_saved("calibration_area", &calibration_area());
}

#[test]
fn the_true_rigs_camera_on_a_noisy_frame_fuses_as_the_saved_outputs() {
    assert_within_rounding_of_saved("true_rig_occluder", &true_rig_occluder());
}

#[test]
fn per_scan_frames_and_a_fixed_guard_fuse_as_the_saved_outputs() {
    assert_within_rounding_of_saved("per_scan_guard_2", &per_scan_guard_2());
}

#[test]
fn the_paper_model_fuses_as_the_saved_outputs() {
    assert_within_rounding_of_saved("paper_model", &paper_model());
}

#[test]
fn the_saved_outputs_read_back_as_written() {
    let mut outputs = SavedOutputs::default();
    outputs.insert("a", vec![0, 1, u32::MAX, 0x3f80_0000]);
    outputs.insert_map(
        "map",
        &DepthMap {
            width: 3,
            height: 1,
            depth_m: vec![1.5, f32::NAN, 2.345_678_9],
        },
    );
    let back = SavedOutputs::decode(&outputs.encode()).expect("decodes");
    assert_eq!(back, outputs);
    let map = back.map("map").expect("map");
    assert_eq!((map.get(0, 0), map.get(1, 0)), (Some(1.5), None));
    let rounded = map.get(2, 0).expect("known");
    assert!(rounded != 2.345_678_9 && (rounded / 2.345_678_9 - 1.0).abs() < 1e-6);
    assert!(back.words("b").is_err());
    assert!(SavedOutputs::decode(b"not zstd").is_err());
    let cut = {
        let mut raw = outputs.encode();
        raw.truncate(raw.len() / 2);
        raw
    };
    assert!(SavedOutputs::decode(&cut).is_err());
}

/// Writes the saved outputs from the fusion as it is now.
///
/// The saved outputs are those of the straightforward f64 fusion. They must not be
/// written again by a faster fusion unless `docs/decisions.md` says why the outputs had to
/// change: the tolerances above hold new arithmetic to the old results, and saving its own
/// results would hold it to nothing.
#[test]
#[ignore = "a development helper"]
fn write_the_saved_outputs() {
    let mut saved = SavedOutputs::default();
    save("calibration_area", &calibration_area(), &mut saved);
    save("true_rig_occluder", &true_rig_occluder(), &mut saved);
    save("per_scan_guard_2", &per_scan_guard_2(), &mut saved);
    save("paper_model", &paper_model(), &mut saved);
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(SAVED);
    let bytes = saved.encode();
    std::fs::write(&path, &bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    println!("{}: {} bytes", path.display(), bytes.len());
}
