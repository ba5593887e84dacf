//! Fusion throughput on the virtual rig's default scene: a realistic sweep (80 scans × 682
//! beams, URG range noise) and a 752×480 frame from the nominal camera. Measured: the whole
//! [`fuse_sweep`] (colouring with its z-buffer) in returns per second, the dense depth map
//! alone per sweep, and rectification per frame — each on rayon's pool and on a one-thread
//! pool, in the same run. `cargo bench --bench fuse`; the last line prints the ratios.

#[path = "../tests/fuse_support/mod.rs"]
mod fuse_support;
#[path = "support/interleave.rs"]
mod interleave;

use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use interleave::interleaved;
use rayon::ThreadPool;
use scanrig::fuse::{
    FuseOptions, MeshRule, Projector, Rectifier, TimedFrame, dense_depth_map, fuse_sweep,
};
use scanrig_sim::scene::Scene;

fn fuse(c: &mut Criterion) {
    let (camera, mechanics) = fuse_support::nominal_rig();
    let scene = Scene::calibration_area();
    let compiled = scene.compile_at(0.0).expect("scene");
    let image = fuse_support::render(&scene, camera);
    let sweep =
        fuse_support::laser_sweep(&compiled, &mechanics, [-0.35, 0.25], 80, Some(3), 0).sweep;
    let projector = Projector::Camera(camera);
    let frames = [TimedFrame {
        stamp_ns: 1_000_000_000,
        image: &image,
    }];
    let options = FuseOptions::default();
    let rule = MeshRule::default();
    let rectifier = Rectifier::new(&camera.model).expect("map");
    let points = sweep.valid_points();
    let one: ThreadPool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");

    let run_fuse = || drop(fuse_sweep(&sweep, &frames, &projector, &options));
    let run_dense = || drop(dense_depth_map(&sweep, &projector, &rule));
    let run_rectify = || drop(rectifier.rectify(&image));

    let mut group = c.benchmark_group("fuse");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(3));
    group.throughput(Throughput::Elements(points as u64));
    group.bench_function("fuse_sweep_rayon", |b| b.iter(run_fuse));
    group.bench_function("fuse_sweep_one_thread", |b| {
        b.iter(|| one.install(run_fuse))
    });
    group.throughput(Throughput::Elements(1));
    group.bench_function("dense_depth_rayon", |b| b.iter(run_dense));
    group.bench_function("dense_depth_one_thread", |b| {
        b.iter(|| one.install(run_dense))
    });
    group.bench_function("rectify_rayon", |b| b.iter(run_rectify));
    group.bench_function("rectify_one_thread", |b| {
        b.iter(|| one.install(run_rectify))
    });
    group.finish();

    let ms = |t: Duration| t.as_secs_f64() * 1e3;
    let whole = interleaved(run_fuse, || one.install(run_fuse));
    let dense = interleaved(run_dense, || one.install(run_dense));
    let rectify = interleaved(run_rectify, || one.install(run_rectify));
    println!(
        "fuse: {points} returns, {}×{} px, {} threads; fuse_sweep {:.2} ms = {:.2} M returns/s \
         (rayon) vs {:.2} ms (one thread), ratio {:.2}; dense depth {:.2} vs {:.2} ms, ratio \
         {:.2}; rectify {:.2} vs {:.2} ms, ratio {:.2}",
        camera.model.width,
        camera.model.height,
        rayon::current_num_threads(),
        ms(whole.0),
        points as f64 / whole.0.as_secs_f64() / 1e6,
        ms(whole.1),
        whole.1.as_secs_f64() / whole.0.as_secs_f64(),
        ms(dense.0),
        ms(dense.1),
        dense.1.as_secs_f64() / dense.0.as_secs_f64(),
        ms(rectify.0),
        ms(rectify.1),
        rectify.1.as_secs_f64() / rectify.0.as_secs_f64(),
    );
}

criterion_group!(benches, fuse);
criterion_main!(benches);
