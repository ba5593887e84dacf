//! Fusion throughput on the virtual rig's default scene: a realistic sweep (80 scans × 682
//! beams, URG range noise) and a 752×480 frame from the nominal camera, all in one run:
//!
//! * the whole [`fuse_sweep`] (projection, mesh raster, occlusion test, dense and sparse
//!   depth maps, colours) in returns per second, on one thread and on two;
//! * its stages, by what the public functions do: [`sparse_depth_map`] is the projection
//!   of every return plus a splat, [`dense_depth_map`] the projection plus the mesh and its
//!   raster; the occlusion test and the colouring are the rest of [`fuse_sweep`];
//! * rectification of a frame;
//! * `tools/numpy_fuse.py`, a plain NumPy + OpenCV fusion of the same sweep and frame,
//!   when `SCANRIG_PYTHON` names a Python with NumPy and OpenCV (`tools/test` makes one).
//!
//! `cargo bench --no-default-features --bench fuse`; the last lines print the figures and
//! ratios (each pair timed alternately, see `support/interleave.rs`; the script against
//! scanrig as the fastest of 5 runs of each), and the one-thread fusion's CPU time, which
//! leaves out the time other programs hold the core (`support/cpu_time.rs`).

#[path = "support/best_of.rs"]
mod best_of;
#[path = "support/cpu_time.rs"]
mod cpu_time;
#[path = "support/fuse_case.rs"]
mod fuse_case;
#[path = "../tests/fuse_support/mod.rs"]
mod fuse_support;
#[path = "support/interleave.rs"]
mod interleave;
#[path = "support/python_tool.rs"]
mod python_tool;

use std::time::Duration;

use best_of::best_of;
use cpu_time::least_cpu_seconds;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use fuse_case::FuseCase;
use interleave::interleaved;
use rayon::ThreadPool;
use scanrig::fuse::{
    FuseOptions, MeshRule, Projector, Rectifier, TimedFrame, dense_depth_map, fuse_sweep,
    sparse_depth_map,
};
use scanrig_core::geometry::RigCamera;
use scanrig_sweep::OrganizedSweep;

fn pool(threads: usize) -> ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool")
}

fn fuse(c: &mut Criterion) {
    let case = fuse_case::calibration_area();
    let (projector, frames) = (case.projector(), case.frames());
    let FuseCase {
        camera,
        image,
        sweep,
    } = &case;
    let options = FuseOptions::default();
    let rule = MeshRule::default();
    let rectifier = Rectifier::new(&camera.model).expect("map");
    let points = sweep.valid_points();
    let (one, two) = (pool(1), pool(2));

    let run_fuse = || drop(fuse_sweep(sweep, &frames, &projector, &options));
    let run_dense = || drop(dense_depth_map(sweep, &projector, &rule));
    let run_sparse = || drop(sparse_depth_map(sweep, &projector));
    let run_rectify = || drop(rectifier.rectify(image));

    let mut group = c.benchmark_group("fuse");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(3));
    group.throughput(Throughput::Elements(points as u64));
    group.bench_function("fuse_sweep_one_thread", |b| {
        b.iter(|| one.install(run_fuse))
    });
    group.bench_function("fuse_sweep_two_threads", |b| {
        b.iter(|| two.install(run_fuse))
    });
    group.bench_function("dense_depth_one_thread", |b| {
        b.iter(|| one.install(run_dense))
    });
    group.bench_function("sparse_depth_one_thread", |b| {
        b.iter(|| one.install(run_sparse))
    });
    group.throughput(Throughput::Elements(1));
    group.bench_function("rectify_one_thread", |b| {
        b.iter(|| one.install(run_rectify))
    });
    group.finish();

    let ms = |t: Duration| t.as_secs_f64() * 1e3;
    let rate = |t: Duration| points as f64 / t.as_secs_f64() / 1e6;
    let (fuse_one, fuse_two) = interleaved(|| one.install(run_fuse), || two.install(run_fuse));
    let (dense, sparse) = interleaved(|| one.install(run_dense), || one.install(run_sparse));
    let (rectify_one, rectify_two) =
        interleaved(|| one.install(run_rectify), || two.install(run_rectify));
    println!(
        "fuse: {points} returns, {}×{} px; fuse_sweep {:.2} ms = {:.1} M returns/s on one \
         thread, {:.2} ms = {:.1} M returns/s on two: {:.2}× one thread",
        camera.model.width,
        camera.model.height,
        ms(fuse_one),
        rate(fuse_one),
        ms(fuse_two),
        rate(fuse_two),
        fuse_one.as_secs_f64() / fuse_two.as_secs_f64(),
    );
    println!(
        "fuse stages, one thread: projection + splat (sparse_depth_map) {:.2} ms; projection \
         + mesh + raster (dense_depth_map) {:.2} ms; occlusion test + colours (the rest of \
         fuse_sweep) {:.2} ms; rectify {:.2} ms ({:.2} ms on two threads)",
        ms(sparse),
        ms(dense),
        ms(fuse_one.saturating_sub(dense)),
        ms(rectify_one),
        ms(rectify_two),
    );
    let cpu = least_cpu_seconds(9, || one.install(run_fuse));
    println!(
        "fuse_sweep CPU time on one thread (least of 9): {:.2} ms = {:.1} M returns per \
         CPU-second",
        cpu * 1e3,
        points as f64 / cpu / 1e6,
    );
    let scanrig_best = best_of(5, || one.install(run_fuse));
    match numpy_reference(sweep, image, *camera) {
        Some(numpy) => println!(
            "fuse against NumPy + OpenCV (tools/numpy_fuse.py, one thread, fastest of 5): \
             scanrig {:.2} ms = {:.1} M returns/s, the script {:.2} ms = {:.1} M returns/s: \
             scanrig's rate is {:.2}× the script's",
            ms(scanrig_best),
            rate(scanrig_best),
            ms(numpy),
            rate(numpy),
            numpy.as_secs_f64() / scanrig_best.as_secs_f64(),
        ),
        None => println!(
            "SKIPPED the NumPy + OpenCV reference: set SCANRIG_PYTHON to a Python with \
             numpy and opencv-python"
        ),
    }
}

/// The fastest of 5 runs of `tools/numpy_fuse.py` on this sweep and frame; `None` without
/// `SCANRIG_PYTHON`.
fn numpy_reference(
    sweep: &OrganizedSweep,
    image: &image::RgbImage,
    camera: RigCamera,
) -> Option<Duration> {
    let python = python_tool::python()?;
    let dir = tempfile::tempdir().expect("tempdir");
    let points: Vec<u8> = sweep
        .points_m
        .iter()
        .flatten()
        .flat_map(|c| c.to_le_bytes())
        .collect();
    std::fs::write(dir.path().join("points.f32"), points).expect("points");
    image.save(dir.path().join("frame.png")).expect("png");
    let fusion = fuse_sweep(
        sweep,
        &[TimedFrame { stamp_ns: 0, image }],
        &Projector::Camera(camera),
        &FuseOptions::default(),
    )
    .expect("fuses");
    let m = camera.model;
    let case = serde_json::json!({
        "points": dir.path().join("points.f32"),
        "image": dir.path().join("frame.png"),
        "width": m.width,
        "height": m.height,
        "k": [m.fx, m.fy, m.cx, m.cy],
        "distortion": m.distortion,
        "rotation": camera.camera_from_rig.rotation_matrix(),
        "translation_m": camera.camera_from_rig.translation_m,
        "radius_px": fusion.silhouette_radius_px,
    });
    let case_path = dir.path().join("case.json");
    std::fs::write(&case_path, case.to_string()).expect("case");
    let report = python_tool::run_fastest_of_5(&python, "numpy_fuse.py", &case_path);
    assert_eq!(
        report["points"].as_u64(),
        Some(sweep.valid_points() as u64),
        "the script fused another sweep: {report}"
    );
    Some(Duration::from_secs_f64(
        report["seconds"].as_f64().expect("seconds"),
    ))
}

criterion_group!(benches, fuse);
criterion_main!(benches);
