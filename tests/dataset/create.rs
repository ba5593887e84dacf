//! `scanrig dataset create` on the demo's outputs: the manifest lists every file with the
//! SHA-256 `sha256sum` computes, describes the recording, calibration and processed result
//! and ties them together by hash; the card says what, who, licence and how to reprocess;
//! the previews are a rendered coloured sweep beside its camera frame and a timeline.

use std::collections::BTreeSet;
use std::process::Command;

use image::RgbImage;
use serde_json::Value;

use crate::common::{python, scanrig};
use crate::{TITLE, demo, path};

fn manifest() -> Value {
    let text = std::fs::read(demo().dataset.join("dataset.json")).expect("dataset.json");
    serde_json::from_slice(&text).expect("JSON")
}

fn keys(value: &Value) -> BTreeSet<&str> {
    value
        .as_object()
        .unwrap_or_else(|| panic!("not an object: {value}"))
        .keys()
        .map(String::as_str)
        .collect()
}

#[test]
fn every_file_is_listed_with_the_sha256_sha256sum_computes() {
    let manifest = manifest();
    let files = manifest["files"].as_array().unwrap();
    let mut roles = BTreeSet::new();
    for file in files {
        assert_eq!(
            keys(file),
            BTreeSet::from(["path", "role", "bytes", "sha256", "media_type"])
        );
        let on_disk = demo().dataset.join(file["path"].as_str().unwrap());
        let out = Command::new("sha256sum").arg(&on_disk).output().unwrap();
        let sum = String::from_utf8_lossy(&out.stdout);
        assert_eq!(
            sum.split_whitespace().next(),
            file["sha256"].as_str(),
            "{file}"
        );
        assert_eq!(std::fs::metadata(&on_disk).unwrap().len(), file["bytes"]);
        roles.insert(file["role"].as_str().unwrap().to_owned());
    }
    assert_eq!(
        roles,
        ["calibration", "card", "preview", "processed", "raw"]
            .map(String::from)
            .into()
    );
    // Only what `process` wrote comes from the demo folder, not the raw file beside it.
    let listed: BTreeSet<&str> = files.iter().map(|f| f["path"].as_str().unwrap()).collect();
    assert!(listed.contains("processed/demo/processed.mcap"));
    assert!(listed.iter().any(|p| p.starts_with("processed/demo/ply/")));
    assert!(!listed.contains("processed/demo/raw.mcap"));
    assert_eq!(manifest["format"], "scanrig-dataset");
    assert_eq!(manifest["version"], 1);
    assert_eq!(manifest["title"], TITLE);
    assert_eq!(manifest["license"], "CC-BY-4.0");
    assert_eq!(
        keys(&manifest),
        BTreeSet::from([
            "format",
            "version",
            "title",
            "author",
            "license",
            "description",
            "created_at",
            "tool_version",
            "files",
            "recordings",
            "calibrations",
            "processed"
        ])
    );
    // The source files are linked or copied, never moved.
    assert!(demo().dir.join("raw.mcap").exists());
}

#[test]
fn the_manifest_describes_the_recording_calibration_and_processed_result() {
    let manifest = manifest();
    let recording = &manifest["recordings"][0];
    assert_eq!(
        keys(recording),
        BTreeSet::from([
            "path",
            "sha256",
            "start",
            "start_ns",
            "duration_s",
            "messages",
            "topics",
            "sweeps",
            "devices",
            "note",
            "drops",
            "gaps",
            "complete"
        ])
    );
    let info = scanrig_log::info(&demo().dir.join("raw.mcap")).unwrap();
    assert_eq!(recording["path"], "raw/raw.mcap");
    assert_eq!(recording["messages"], info.messages);
    assert_eq!(recording["complete"], true);
    let scans = recording["topics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["topic"] == "/urg/scip")
        .expect("/urg/scip listed");
    let scip = info.topics.iter().find(|t| t.topic == "/urg/scip").unwrap();
    assert_eq!(scans["count"], scip.count);
    assert!(recording["sweeps"].as_u64().unwrap() >= 4, "{recording}");
    let laser = &recording["devices"][0];
    assert_eq!(laser["kind"], "laser");
    assert!(
        laser["model"].as_str().unwrap().contains("UBG-04LX-F01"),
        "{laser}"
    );
    assert!(!laser["serial"].as_str().unwrap().is_empty());
    assert!(!laser["firmware"].as_str().unwrap().is_empty());

    let calibration = &manifest["calibrations"][0];
    assert_eq!(calibration["path"], "calibration/calibration.toml");
    let sections: BTreeSet<&str> = calibration["estimated"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["section"].as_str().unwrap())
        .collect();
    assert!(sections.contains("camera"), "{calibration}");
    let camera = calibration["estimated"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["section"] == "camera")
        .unwrap();
    assert_eq!(camera["residual_unit"], "px");
    assert!(camera["residual_rms"].as_f64().unwrap() > 0.0);

    let processed = &manifest["processed"][0];
    assert_eq!(processed["raw"], serde_json::json!(["raw/raw.mcap"]));
    assert_eq!(processed["calibration"], "calibration/calibration.toml");
    assert_eq!(processed["calibration_sha256"], calibration["sha256"]);
    let sweeps = scanrig_log::LogReader::open(&[demo().dir.join("processed.mcap")])
        .unwrap()
        .messages(&scanrig_log::Filter::topics(["/sweep/points"]))
        .count();
    assert_eq!(processed["sweeps"], sweeps);
}

#[test]
fn a_processed_result_whose_sources_are_left_out_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let target = tmp.path().join("incomplete");
    let out = scanrig(&[
        "dataset",
        "create",
        path(&target),
        "--recording",
        path(&demo().dir.join("raw.mcap")),
        "--processed",
        path(&demo().dir),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("was made from the calibration") && stderr.contains("--calibration"),
        "{stderr}"
    );
    assert!(!target.exists(), "nothing laid out for a refused dataset");
    // An existing dataset is never overwritten.
    let again = scanrig(&[
        "dataset",
        "create",
        path(&demo().dataset),
        "--recording",
        path(&demo().dir.join("raw.mcap")),
    ]);
    assert_eq!(again.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&again.stderr).contains("not empty"));
}

#[test]
fn the_card_says_what_who_licence_and_how_to_reprocess() {
    let card = std::fs::read_to_string(demo().dataset.join("README.md")).unwrap();
    for expected in [
        &format!("# {TITLE}"),
        "A checkerboard in eight poses",
        "| author | scanrig tests |",
        "| licence | CC-BY-4.0 |",
        "| `raw/raw.mcap` |",
        "scanrig process raw/raw.mcap -c calibration/calibration.toml -o reprocessed/demo",
        "scanrig dataset verify",
        "](preview/demo.png)",
        "](preview/raw.timeline.svg)",
    ] {
        assert!(
            card.contains(expected),
            "{expected:?} missing from:\n{card}"
        );
    }
}

/// Pixels whose channels differ (coloured, not the grey of uncoloured points or background).
fn coloured_pixels(image: &RgbImage, x0: u32, x1: u32) -> usize {
    (x0..x1)
        .flat_map(|x| (0..image.height()).map(move |y| (x, y)))
        .filter(|&(x, y)| {
            let [r, g, b] = image.get_pixel(x, y).0;
            r.abs_diff(g) > 12 || g.abs_diff(b) > 12 || r.abs_diff(b) > 12
        })
        .count()
}

#[test]
fn the_sweep_preview_is_a_rendered_coloured_sweep_beside_its_camera_frame() {
    let picture = image::open(demo().dataset.join("preview/demo.png"))
        .expect("a PNG")
        .to_rgb8();
    let render_width = 640;
    assert_eq!(picture.height(), 480);
    assert!(picture.width() > render_width + 400, "{}", picture.width());
    // The rendered view: points in the camera's colours cover a good part of it.
    let area = (render_width * picture.height()) as usize;
    let coloured = coloured_pixels(&picture, 0, render_width);
    assert!(coloured > area / 50, "{coloured} coloured pixels of {area}");
    // Beside it, the frame: the rectified camera image, scaled, not the render's background.
    let frame_distinct: BTreeSet<[u8; 3]> = (render_width..picture.width())
        .step_by(7)
        .flat_map(|x| (0..480).step_by(7).map(move |y| (x, y)))
        .map(|(x, y)| picture.get_pixel(x, y).0)
        .collect();
    assert!(
        frame_distinct.len() > 200,
        "{} colours",
        frame_distinct.len()
    );
}

#[test]
fn the_timeline_preview_is_an_svg_with_one_rate_line_per_topic() {
    let svg_path = demo().dataset.join("preview/raw.timeline.svg");
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    let info = scanrig_log::info(&demo().dir.join("raw.mcap")).unwrap();
    assert_eq!(svg.matches("class=\"rate\"").count(), info.topics.len());
    for topic in &info.topics {
        assert!(
            svg.contains(&format!(">{}<", topic.topic)),
            "{}",
            topic.topic
        );
    }
    let Some(python) = python() else { return };
    // An independent XML parser reads it as SVG.
    let out = Command::new(python)
        .args([
            "-c",
            "import sys, xml.etree.ElementTree as E; r = E.parse(sys.argv[1]).getroot(); \
             print(r.tag, len(r.findall('{http://www.w3.org/2000/svg}polyline')))",
        ])
        .arg(&svg_path)
        .output()
        .unwrap();
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        format!("{{http://www.w3.org/2000/svg}}svg {}", info.topics.len())
    );
}
