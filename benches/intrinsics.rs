//! Camera intrinsics on 20 rendered 752×480 checkerboard views, detection + solve, against
//! OpenCV on the same PNG files in the same run: `cargo bench --bench intrinsics`
//! (`--no-default-features` skips the rerun build). OpenCV runs through `SCANRIG_PYTHON`
//! (`tools/opencv_calibrate.py`: imread + findChessboardCorners + cornerSubPix +
//! calibrateCameraExtended, the fastest of 5 runs); without it only scanrig is timed.
//!
//! * `scanrig_rayon`: PNG decode + [`detect_board`] per image on rayon's pool (as the CLI
//!   does) + [`calibrate_intrinsics`].
//! * `scanrig_one_thread`: the same on a one-thread pool, to compare with OpenCV's single
//!   thread like for like.

#[path = "support/best_of.rs"]
mod best_of;
#[path = "support/python_tool.rs"]
mod python_tool;

use std::path::{Path, PathBuf};

use best_of::best_of;
use criterion::{Criterion, criterion_group, criterion_main};
use rayon::prelude::*;
use scanrig_calib::{
    Board, BoardSize, IntrinsicsOptions, View, calibrate_intrinsics, detect_board,
};
use scanrig_core::geometry::RigCamera;
use scanrig_devices::camera::PixelEncoding;
use scanrig_sim::camera::{SimCamera, SimCameraConfig};
use scanrig_sim::rig::TrueRig;
use scanrig_sim::scene::{Scene, intrinsics_schedule};

const BOARD: Board = Board {
    size: BoardSize { cols: 8, rows: 6 },
    square_m: 0.06,
};

/// The 20 poses of tests/calib_intrinsics.rs, rendered with realistic noise into `dir`.
fn render_views(dir: &Path) -> Vec<PathBuf> {
    let schedule = intrinsics_schedule("board", 10.0);
    let mut scene = Scene::calibration_area();
    scene.schedule = Some(schedule.clone());
    let mut config = SimCameraConfig::new(RigCamera::from_calibration(
        &TrueRig::default().calibration(),
    ));
    config.encoding = PixelEncoding::Mono8;
    config.seed = 7;
    let mut sim = SimCamera::new(&config, scene).expect("camera");
    (0..schedule.poses.len())
        .map(|pose| {
            let t_s = schedule.pose_start_s(pose) + 1.0;
            let frame = sim
                .frame((t_s * config.timing.rate_hz).round() as u64)
                .expect("frame");
            let path = dir.join(format!("view_{pose:02}.png"));
            image::save_buffer(
                &path,
                &frame.data,
                frame.width,
                frame.height,
                image::ExtendedColorType::L8,
            )
            .expect("png");
            path
        })
        .collect()
}

/// Decode + detect + calibrate, as `scanrig calibrate intrinsics --images` does.
fn scanrig_calibrate(paths: &[PathBuf]) -> f64 {
    let views = scanrig_detect(paths);
    calibrate_intrinsics(&views, BOARD, &IntrinsicsOptions::default())
        .expect("calibrates")
        .camera
        .fx
}

/// Decode + detect.
fn scanrig_detect(paths: &[PathBuf]) -> Vec<View> {
    let views: Vec<View> = paths
        .par_iter()
        .filter_map(|p| {
            let gray = image::open(p).ok()?.to_luma8();
            let corners = detect_board(&gray, BOARD.size)?;
            Some(View {
                name: p.display().to_string(),
                image_size: [gray.width(), gray.height()],
                corners_px: corners,
            })
        })
        .collect();
    assert_eq!(views.len(), paths.len(), "a board was missed");
    views
}

fn intrinsics(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("tempdir");
    let paths = render_views(dir.path());
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");

    let mut group = c.benchmark_group("intrinsics_20_views_752x480");
    group.sample_size(10);
    group.bench_function("scanrig_rayon", |b| b.iter(|| scanrig_calibrate(&paths)));
    group.bench_function("scanrig_one_thread", |b| {
        b.iter(|| one_thread.install(|| scanrig_calibrate(&paths)))
    });
    let views = scanrig_detect(&paths);
    group.bench_function("calibration_only_one_thread", |b| {
        b.iter(|| {
            one_thread
                .install(|| calibrate_intrinsics(&views, BOARD, &IntrinsicsOptions::default()))
        })
    });
    group.finish();

    let rayon_s = best_of(5, || {
        scanrig_calibrate(&paths);
    })
    .as_secs_f64();
    let single_s = best_of(5, || {
        one_thread.install(|| scanrig_calibrate(&paths));
    })
    .as_secs_f64();
    let detect_s = best_of(5, || {
        one_thread.install(|| scanrig_detect(&paths));
    })
    .as_secs_f64();
    let views = scanrig_detect(&paths);
    let result =
        calibrate_intrinsics(&views, BOARD, &IntrinsicsOptions::default()).expect("calibrates");
    println!("refinement: {} residual evaluations", result.evaluations);
    let solve_s = best_of(5, || {
        one_thread
            .install(|| calibrate_intrinsics(&views, BOARD, &IntrinsicsOptions::default()))
            .expect("calibrates");
    })
    .as_secs_f64();
    println!(
        "scanrig one thread: decode + detection {:.1} ms, calibration {:.1} ms",
        detect_s * 1e3,
        solve_s * 1e3
    );
    let Some(python) = python_tool::python() else {
        println!("SKIPPED OpenCV comparison: set SCANRIG_PYTHON to a Python with opencv-python");
        return;
    };
    let case = dir.path().join("case.json");
    std::fs::write(
        &case,
        serde_json::to_vec(&serde_json::json!({
            "images": paths, "cols": 8, "rows": 6, "square_m": 0.06,
        }))
        .expect("json"),
    )
    .expect("case");
    let report = python_tool::run_fastest_of_5(&python, "opencv_calibrate.py", &case);
    let seconds = &report["seconds"];
    let cv_s = seconds["total"].as_f64().expect("total");
    println!(
        "best of 5: scanrig {:.1} ms (rayon), {:.1} ms (one thread); OpenCV {:.1} ms \
         (detection {:.1} ms, calibration {:.1} ms); scanrig/OpenCV = {:.2} (rayon), {:.2} \
         (one thread)",
        rayon_s * 1e3,
        single_s * 1e3,
        cv_s * 1e3,
        seconds["detection"].as_f64().unwrap_or(f64::NAN) * 1e3,
        seconds["calibration"].as_f64().unwrap_or(f64::NAN) * 1e3,
        rayon_s / cv_s,
        single_s / cv_s,
    );
}

criterion_group!(benches, intrinsics);
criterion_main!(benches);
