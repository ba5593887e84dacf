//! Cost of one simulated URG scan (682 steps) of the default scene, ideal (one ray per step)
//! and realistic (noise plus mixed-return sub-rays): `cargo bench --bench laser_scan`.
//! The target is under 1 ms per scan, so the emulator keeps up with a 25 ms scan period with
//! room for the camera renderer.

use criterion::{Criterion, criterion_group, criterion_main};
use scanrig_core::rig::ScannerMechanics;
use scanrig_sim::laser::{Laser, LaserConfig, ScanTiming, UrgGeometry};
use scanrig_sim::scene::Scene;

fn scans(c: &mut Criterion) {
    let scene = Scene::calibration_area()
        .compile_at(0.0)
        .expect("default scene is valid");
    let timing = ScanTiming {
        step0_time_s: 0.0,
        period_s: 0.025,
    };
    let tilt = |t: f64| -0.3 + 4.0 * t;
    let geometry = UrgGeometry::UBG_04LX_F01;
    let mechanics = ScannerMechanics::nominal();
    for (name, config) in [
        ("scan_ideal", LaserConfig::ideal(geometry, mechanics)),
        ("scan_realistic", LaserConfig::new(geometry, mechanics)),
    ] {
        let mut laser = Laser::new(config, 1);
        c.bench_function(name, |b| b.iter(|| laser.scan(&scene, timing, tilt)));
    }
}

criterion_group!(benches, scans);
criterion_main!(benches);
