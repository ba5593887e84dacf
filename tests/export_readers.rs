//! The processed outputs read back by independent tools: `/sweep/points` in an MCAP unpacked
//! by rosbags + numpy from the message's own field table, Open3D reads the PLY and PCD files
//! (points, colours, the organized grid), and rerun's own CLI verifies the .rrd and its
//! Python reader finds every entity with the values logged.

mod common;

use std::path::Path;

use common::{python, run_python_tool};
use scanrig::export::{SweepCloud, pointcloud2, write_pcd, write_ply};
use scanrig_log::msg::sensor_msgs::{PointCloud2, PointField};
use scanrig_log::{LogWriter, MessageTimes, WriterOptions};
use scanrig_sweep::OrganizedSweep;
use serde_json::json;

/// A 3-scan × 4-beam sweep on a tilted wall, with holes at (0, 2) and (2, 0), intensities,
/// and a colour per cell.
fn sample() -> (OrganizedSweep, Vec<[u8; 3]>) {
    let (rows, width) = (3usize, 4usize);
    let cells = rows * width;
    let hole = |i: usize| i == 2 || i == 8;
    let points_m = (0..cells)
        .map(|i| {
            let (r, c) = ((i / width) as f32, (i % width) as f32);
            if hole(i) {
                [f32::NAN; 3]
            } else {
                [2.0 + 0.25 * r, -0.5 + 0.25 * c, 0.125 * r - 0.375]
            }
        })
        .collect();
    let sweep = OrganizedSweep {
        index: 3,
        width,
        first_step: 44,
        scan_stamps_ns: (0..rows as i64)
            .map(|r| common::T0_NS as i64 + r * 25_000_000)
            .collect(),
        points_m,
        time_s: (0..cells).map(|i| i as f32 * 1e-3).collect(),
        intensity: Some((0..cells).map(|i| 100.0 * i as f32).collect()),
    };
    let rgb = (0..cells)
        .map(|i| [(20 * i) as u8, 255 - (20 * i) as u8, (i % 3 * 100) as u8])
        .collect();
    (sweep, rgb)
}

/// Writes a JSON file for a Python check and returns its path.
fn write_json(path: &Path, value: &serde_json::Value) -> std::path::PathBuf {
    std::fs::write(path, serde_json::to_vec_pretty(value).unwrap()).unwrap();
    path.to_path_buf()
}

#[test]
fn numpy_unpacks_sweep_points_from_their_field_table() {
    let Some(python) = python() else { return };
    let (sweep, rgb) = sample();
    let plain = OrganizedSweep {
        intensity: None,
        ..sweep.clone()
    };
    let clouds = [
        SweepCloud::new(&sweep, Some(&rgb)).unwrap(),
        SweepCloud::new(&plain, None).unwrap(),
    ];
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("processed.mcap");
    let writer = LogWriter::create(&mcap, WriterOptions::default()).unwrap();
    let channel = writer.add_channel::<PointCloud2>("/sweep/points").unwrap();
    for cloud in &clouds {
        let t = cloud.sweep().start_ns().unwrap() as u64;
        let times = MessageTimes {
            log_time_ns: t,
            publish_time_ns: t,
        };
        let msg = pointcloud2::to_point_cloud2(cloud).unwrap();
        writer.write(channel, times, &msg).unwrap();
    }
    writer.finish().unwrap();

    // The layout drawn in src/export/pointcloud2.rs, with and without intensity and rgb.
    let field = |name: &str, offset: u32, datatype: u8| json!([name, offset, datatype]);
    let (f32_, u16_) = (PointField::FLOAT32, PointField::UINT16);
    let xyz = [
        field("x", 0, f32_),
        field("y", 4, f32_),
        field("z", 8, f32_),
    ];
    let layouts = [
        vec![
            field("intensity", 12, f32_),
            field("rgb", 16, f32_),
            field("t", 20, f32_),
            field("ring", 24, u16_),
        ],
        vec![field("t", 12, f32_), field("ring", 16, u16_)],
    ];
    let expected: Vec<_> = clouds
        .iter()
        .zip(layouts)
        .map(|(cloud, rest)| {
            let s = cloud.sweep();
            json!({
                "stamp_ns": s.start_ns(),
                "frame_id": "rig",
                "height": s.rows(),
                "width": s.width,
                "fields": xyz.iter().cloned().chain(rest).collect::<Vec<_>>(),
                "points": s.points_m,
                "rgb": cloud.rgb(),
                "intensity": s.intensity,
                "ring": (0..s.points_m.len()).map(|i| i / s.width).collect::<Vec<_>>(),
                "t": s.time_s,
            })
        })
        .collect();
    let expected = write_json(&dir.path().join("expected.json"), &json!(expected));
    let out = run_python_tool(&python, "check_pointcloud2.py", &[&mcap, &expected]);
    assert!(out.contains("/sweep/points ok: 2 clouds"), "{out}");
}

#[test]
fn open3d_reads_ply_and_pcd_with_colours() {
    let Some(python) = python() else { return };
    let (sweep, rgb) = sample();
    let cloud = SweepCloud::new(&sweep, Some(&rgb)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let ply_path = dir.path().join("sweep_0003.ply");
    let pcd_path = dir.path().join("sweep_0003.pcd");
    write_ply(&ply_path, &cloud).unwrap();
    write_pcd(&pcd_path, &cloud).unwrap();
    // serde_json writes NaN as null: the holes.
    let expected = write_json(
        &dir.path().join("expected.json"),
        &json!({
            "width": sweep.width,
            "height": sweep.rows(),
            "points": sweep.points_m,
            "colors": rgb,
            "intensity": sweep.intensity,
        }),
    );
    let out = run_python_tool(
        &python,
        "check_open3d.py",
        &[&ply_path, &pcd_path, &expected],
    );
    assert!(out.contains("PLY ok: 10 points"), "{out}");
    assert!(out.contains("PCD ok: 4x3 organized, 10 returns"), "{out}");
}

#[cfg(feature = "rerun")]
mod rerun_file {
    use super::*;
    use scanrig::export::{DepthView, RerunExporter, RerunTarget};
    use scanrig_core::rig::{CameraModel, RigidTransform};
    use scanrig_log::msg::sensor_msgs::Image;
    use scanrig_log::msg::std_msgs::Header;

    #[test]
    fn rerun_verifies_the_rrd_and_reads_back_every_entity() {
        let Some(python) = python() else { return };
        let (sweep, rgb) = sample();
        let start_ns = sweep.start_ns().unwrap();
        let camera = CameraModel {
            width: 4,
            height: 3,
            fx: 5.0,
            fy: 5.5,
            cx: 1.5,
            cy: 1.25,
            ..CameraModel::nominal()
        };
        let camera_from_rig = RigidTransform::nominal_camera_from_rig();
        let image = Image {
            header: Header::new(start_ns + 1_000_000, "camera_optical"),
            height: 3,
            width: 4,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 12,
            data: (0..36).collect(),
        };
        let depth_m: Vec<f32> = (0..12)
            .map(|i| {
                if i == 5 {
                    f32::NAN
                } else {
                    1.0 + i as f32 / 8.0
                }
            })
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let rrd = dir.path().join("scan.rrd");

        let exporter = RerunExporter::open(RerunTarget::File(rrd.clone())).unwrap();
        exporter.log_camera(&camera, &camera_from_rig).unwrap();
        exporter.log_image(&image).unwrap();
        exporter
            .log_depth(
                start_ns + 1_000_000,
                &DepthView::new(4, 3, &depth_m).unwrap(),
            )
            .unwrap();
        exporter
            .log_sweep(&SweepCloud::new(&sweep, Some(&rgb)).unwrap())
            .unwrap();
        for (i, tilt) in [-0.25, 0.0, 0.25].into_iter().enumerate() {
            exporter
                .log_tilt(start_ns + i as i64 * 10_000_000, tilt)
                .unwrap();
        }
        exporter
            .log_clock_residual("urg", start_ns, 2.5e-4)
            .unwrap();
        exporter.finish().unwrap();

        let rig_from_camera = camera_from_rig.inverse();
        let returns: Vec<usize> = (0..sweep.points_m.len())
            .filter(|&i| sweep.points_m[i][0].is_finite())
            .collect();
        let rgba = |c: [u8; 3]| u32::from_be_bytes([c[0], c[1], c[2], 255]);
        let depth_bytes: Vec<u8> = depth_m
            .iter()
            .flat_map(|d| if d.is_finite() { *d } else { 0.0 }.to_le_bytes())
            .collect();
        // Per entity: whether it is static, the `sensor` times (ns) of its rows, and each
        // component's instances per row.
        let expected = write_json(
            &dir.path().join("expected.json"),
            &json!({
                "/rig": {"static": true, "timelines": [], "components": {"ViewCoordinates:xyz": [[[5, 4, 1]]]}},
                "/rig/camera": {"static": true, "components": {
                    "Transform3D:translation": [[rig_from_camera.translation_m]],
                    "Transform3D:quaternion": [[rig_from_camera.rotation_xyzw]],
                    "Pinhole:image_from_camera": [[[5.0, 0.0, 0.0, 0.0, 5.5, 0.0, 1.5, 1.25, 1.0]]],
                    "Pinhole:resolution": [[[4.0, 3.0]]],
                    "Pinhole:camera_xyz": [[[3, 2, 5]]],
                }},
                "/rig/camera/image": {"static": false, "sensor_ns": [start_ns + 1_000_000],
                    "components": {"Image:buffer": [[image.data]]}},
                "/rig/camera/depth": {"static": false, "sensor_ns": [start_ns + 1_000_000],
                    "components": {"DepthImage:buffer": [[depth_bytes]], "DepthImage:meter": [[1.0]]}},
                "/rig/points": {"static": false, "timelines": ["sensor"], "sensor_ns": [start_ns], "components": {
                    "Points3D:positions": [returns.iter().map(|&i| sweep.points_m[i]).collect::<Vec<_>>()],
                    "Points3D:colors": [returns.iter().map(|&i| rgba(rgb[i])).collect::<Vec<_>>()],
                }},
                "/plots/servo/tilt_rad": {"static": false, "timelines": ["sensor"],
                    "sensor_ns": [start_ns, start_ns + 10_000_000, start_ns + 20_000_000],
                    "components": {"Scalars:scalars": [[-0.25], [0.0], [0.25]]}},
                "/plots/clock/urg/residual_ms": {"static": false, "sensor_ns": [start_ns],
                    "components": {"Scalars:scalars": [[0.25]]}},
            }),
        );
        let out = run_python_tool(&python, "check_rrd.py", &[&rrd, &expected]);
        assert!(out.contains("rrd verify: ok"), "{out}");
        assert!(out.contains("7 entities as expected"), "{out}");
    }
}

/// tools/make_blueprint.py writes a blueprint rerun loads, bound to scanrig's application id
/// and laid out over the exporter's entities; the committed tools/scanrig.rbl loads too.
#[test]
fn blueprint_script_writes_a_blueprint_rerun_loads() {
    let Some(python) = python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let fresh = dir.path().join("scanrig.rbl");
    run_python_tool(&python, "make_blueprint.py", &[&fresh]);
    let committed = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/scanrig.rbl");
    for rbl in [&fresh, &committed] {
        let out = run_python_tool(&python, "check_rrd.py", &[rbl]);
        assert!(
            out.contains(
                "blueprint scanrig: views /plots/clock, /plots/servo, /rig, /rig/camera; \
                 timeline sensor"
            ),
            "{}: {out}",
            rbl.display()
        );
    }
}

/// tools/foxglove-layout.json is a layout Foxglove imports (configById + layout tree) and
/// shows the data contract's topics: a topic renamed in one place and not the other would
/// leave a panel silently empty.
#[test]
fn foxglove_layout_shows_the_processed_topics() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/foxglove-layout.json");
    let layout: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let panels = layout["configById"].as_object().expect("configById");
    let panel = |kind: &str| {
        panels
            .iter()
            .find(|(id, _)| id.split('!').next() == Some(kind))
            .map(|(_, config)| config)
            .unwrap_or_else(|| panic!("no {kind} panel"))
    };
    let three_d = panel("3D");
    assert_eq!(three_d["topics"]["/sweep/points"]["visible"], true);
    assert_eq!(three_d["topics"]["/sweep/points"]["colorField"], "rgb");
    assert_eq!(three_d["topics"]["/tf"]["visible"], true);
    assert_eq!(three_d["followTf"], "rig");
    let image = &panel("Image")["imageMode"];
    assert_eq!(image["imageTopic"], "/camera/image_rect");
    assert_eq!(image["calibrationTopic"], "/camera/camera_info");
    assert_eq!(
        panel("Plot")["paths"][0]["value"],
        "/servo/joint_states.position[0]"
    );
    // Every panel the tree names is configured, and every configured panel is placed.
    fn leaves(node: &serde_json::Value, out: &mut Vec<String>) {
        match node {
            serde_json::Value::String(id) => out.push(id.clone()),
            _ => ["first", "second"]
                .iter()
                .for_each(|k| leaves(&node[k], out)),
        }
    }
    let mut placed = Vec::new();
    leaves(&layout["layout"], &mut placed);
    placed.sort();
    let mut configured: Vec<String> = panels.keys().cloned().collect();
    configured.sort();
    assert_eq!(placed, configured);
}
