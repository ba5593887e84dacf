//! Cost of one 752×480 frame of the default scene (board at its first scheduled pose) from
//! the virtual camera: `cargo bench --bench render`.
//!
//! * `rayon_table`: the renderer as configured by default — adaptive 3×3 anti-aliasing, the
//!   per-corner ray table, rows on rayon's pool (all cores). Target: under 20 ms.
//! * `one_thread_table`: the same on a one-thread pool, to separate the threads' gain.
//! * `naive_one_thread_exact`: the naive baseline — one thread, the distortion inverted for
//!   every ray (no table).
//! * `cached_noisy_rgb8`: a realistic frame when the scene has not moved (the cache's clean
//!   image plus exposure, vignetting, noise and quantisation) — the load-test path; two
//!   cameras at 60 fps need it under ~8 ms.

use criterion::{Criterion, criterion_group, criterion_main};
use scanrig_sim::camera::{RayMode, Renderer, SimCamera, SimCameraConfig};
use scanrig_sim::scene::{SCHEDULE_START_S, Scene};

fn render(c: &mut Criterion) {
    let scene = Scene::calibration_area();
    let t_s = SCHEDULE_START_S + 1.0;
    let compiled = scene.compile_at(t_s).expect("default scene is valid");
    let config = SimCameraConfig::nominal();
    let renderer = |rays| Renderer::new(&config.camera, rays, config.antialias, config.shading);
    let one_thread = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");

    let mut group = c.benchmark_group("render_752x480");
    group.sample_size(10);
    let table = renderer(RayMode::Table);
    group.bench_function("rayon_table", |b| b.iter(|| table.render(&compiled)));
    group.bench_function("one_thread_table", |b| {
        b.iter(|| one_thread.install(|| table.render(&compiled)))
    });
    let exact = renderer(RayMode::Exact);
    group.bench_function("naive_one_thread_exact", |b| {
        b.iter(|| one_thread.install(|| exact.render(&compiled)))
    });
    let mut camera = SimCamera::new(&config, scene).expect("valid camera");
    let stats = table.render(&compiled).stats();
    println!(
        "rays per frame: {} ({} of {} pixels supersampled)",
        stats.rays_cast,
        stats.supersampled_pixels,
        752 * 480
    );
    let mut index = 0;
    group.bench_function("cached_noisy_rgb8", |b| {
        b.iter(|| {
            index += 1;
            camera.frame(index % 100).expect("a frame")
        })
    });
    group.finish();
}

criterion_group!(benches, render);
criterion_main!(benches);
