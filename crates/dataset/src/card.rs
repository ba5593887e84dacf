//! The dataset card (`README.md`), generated from the manifest: what the dataset is, who made
//! it, its licence, when it was recorded, how to reprocess it with scanrig, and a table of its
//! recordings, calibrations and processed results with their previews.

use std::fmt::Write;

use crate::manifest::{Manifest, Role};

/// The card's Markdown; `previews` are the manifest paths of the pictures written beside it.
pub fn render(manifest: &Manifest, previews: &[(String, Role)]) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# {}\n", manifest.title);
    if let Some(description) = &manifest.description {
        let _ = writeln!(out, "{description}\n");
    }
    let _ = writeln!(out, "| | |\n|---|---|");
    let _ = writeln!(
        out,
        "| author | {} |",
        manifest.author.as_deref().unwrap_or("not given")
    );
    let _ = writeln!(
        out,
        "| licence | {} |",
        manifest.license.as_deref().unwrap_or("not given")
    );
    let first = manifest
        .recordings
        .iter()
        .filter_map(|r| r.start.as_deref())
        .min();
    let _ = writeln!(out, "| recorded | {} |", first.unwrap_or("unknown"));
    let _ = writeln!(
        out,
        "| created | {} by scanrig {} |",
        manifest.created_at, manifest.tool_version
    );
    let _ = writeln!(
        out,
        "| files | {} raw, calibration and processed files, {:.1} MB, each listed with its SHA-256 in `dataset.json` |\n",
        manifest.files.len(),
        manifest.bytes() as f64 / 1e6
    );

    recordings(&mut out, manifest, previews);
    calibrations(&mut out, manifest);
    processed(&mut out, manifest, previews);

    let _ = writeln!(out, "## Use it\n");
    let _ = writeln!(out, "```");
    let _ = writeln!(
        out,
        "scanrig dataset verify .            # every file intact?"
    );
    for p in &manifest.processed {
        let raw: Vec<&str> = p.raw.iter().map(String::as_str).collect();
        let _ = writeln!(
            out,
            "scanrig process {} -c {} -o reprocessed/{}",
            raw.join(" "),
            p.calibration,
            p.path.rsplit('/').next().unwrap_or("out")
        );
    }
    if manifest.processed.is_empty() {
        for r in &manifest.recordings {
            let calibration = manifest
                .calibrations
                .first()
                .map_or("CALIBRATION.toml", |c| c.path.as_str());
            let _ = writeln!(out, "scanrig process {} -c {calibration} -o out", r.path);
        }
    }
    let _ = writeln!(out, "```");
    out
}

fn recordings(out: &mut String, manifest: &Manifest, previews: &[(String, Role)]) {
    if manifest.recordings.is_empty() {
        return;
    }
    let _ = writeln!(out, "## Recordings\n");
    let _ = writeln!(
        out,
        "| file | start | duration | sweeps | messages | devices | note | drops | gaps |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|---|---|---|");
    for r in &manifest.recordings {
        let devices: Vec<String> = r
            .devices
            .iter()
            .map(|d| {
                format!(
                    "{} {} (serial {}, firmware {})",
                    d.kind, d.model, d.serial, d.firmware
                )
            })
            .collect();
        let _ = writeln!(
            out,
            "| `{}` | {} | {:.1} s | {} | {} | {} | {} | {} | {} |",
            r.path,
            r.start.as_deref().unwrap_or("-"),
            r.duration_s,
            r.sweeps,
            r.messages,
            cell(&devices.join("; ")),
            cell(r.note.as_deref().unwrap_or("")),
            r.drops.values().sum::<u64>(),
            r.gaps.len()
        );
    }
    out.push('\n');
    for r in &manifest.recordings {
        let stem = r
            .path
            .rsplit('/')
            .next()
            .unwrap_or("")
            .trim_end_matches(".mcap");
        let timeline = format!("preview/{stem}.timeline.svg");
        if previews.iter().any(|(p, _)| *p == timeline) {
            let _ = writeln!(out, "![timeline of {}]({timeline})\n", r.path);
        }
    }
}

fn calibrations(out: &mut String, manifest: &Manifest) {
    if manifest.calibrations.is_empty() {
        return;
    }
    let _ = writeln!(out, "## Calibrations\n");
    let _ = writeln!(
        out,
        "| file | section | method | date | residual RMS | residual max |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|---|");
    for c in &manifest.calibrations {
        if c.estimated.is_empty() {
            let _ = writeln!(out, "| `{}` | nominal | - | - | - | - |", c.path);
        }
        for e in &c.estimated {
            let _ = writeln!(
                out,
                "| `{}` | {} | {} | {} | {:.4} {} | {:.4} {} |",
                c.path,
                e.section,
                e.method,
                e.date,
                e.residual_rms,
                e.residual_unit,
                e.residual_max,
                e.residual_unit
            );
        }
    }
    out.push('\n');
}

fn processed(out: &mut String, manifest: &Manifest, previews: &[(String, Role)]) {
    if manifest.processed.is_empty() {
        return;
    }
    let _ = writeln!(out, "## Processed results\n");
    let _ = writeln!(
        out,
        "| folder | sweeps | made from | calibration | processed at |"
    );
    let _ = writeln!(out, "|---|---|---|---|---|");
    for p in &manifest.processed {
        let raw: Vec<String> = p.raw.iter().map(|r| format!("`{r}`")).collect();
        let _ = writeln!(
            out,
            "| `{}` | {} | {} | `{}` | {} |",
            p.path,
            p.sweeps,
            raw.join(", "),
            p.calibration,
            p.processed_at
        );
    }
    out.push('\n');
    for p in &manifest.processed {
        let name = p.path.rsplit('/').next().unwrap_or("");
        let picture = format!("preview/{name}.png");
        if previews.iter().any(|(e, _)| *e == picture) {
            let _ = writeln!(
                out,
                "![a sweep of {} rendered with its colours, beside the camera frame that coloured it]({picture})\n",
                p.path
            );
        }
    }
}

/// Text made safe for a Markdown table cell.
fn cell(text: &str) -> String {
    text.replace('|', "\\|").replace('\n', " ")
}
