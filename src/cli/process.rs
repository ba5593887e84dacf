//! `scanrig process`: runs [`scanrig::jobs::process`] and prints its report; `s3://`
//! recordings and calibration are read through the remote opener, and an `s3://` output
//! folder is made here and published ([`scanrig_batch::process_to_store`]).

use std::process::ExitCode;

use scanrig::jobs::process::{ProcessOptions, ProcessReport, process};

use super::args::ProcessArgs;
use super::progress::StderrProgress;

/// The bar `process` draws on a terminal while it writes the sweeps.
const BAR: &str = "{spinner} processing [{bar:30}] {pos}/{len} sweeps, {per_sec}, {eta} left";

pub fn run(args: &ProcessArgs) -> anyhow::Result<ExitCode> {
    let remote = super::remote::open_urls(
        args.inputs.iter().chain([&args.calibration]),
        &args.endpoint,
    )?;
    let mut options = ProcessOptions::new(
        args.inputs.clone(),
        args.calibration.clone(),
        args.output.clone(),
    );
    options.start_s = args.start;
    options.end_s = args.end;
    options.pcd = args.pcd;
    options.depth_png = args.depth_png;
    options.camera_topic = args.camera.topic.clone();
    args.sources.apply(&mut options.sweep);
    set_live(&mut options, args)?;
    let progress = if args.json {
        StderrProgress::lines()
    } else {
        StderrProgress::with_bar(BAR)
    };
    let report = if scanrig_log::source::is_url(&args.output) {
        let store = args.endpoint.options();
        scanrig_batch::process_to_store(&options, &args.output, &store, &progress)?
    } else {
        process(&options, &progress)?
    };
    let fetched_bytes = remote.map(|r| r.fetched_bytes());
    if args.json {
        let mut json = serde_json::to_value(&report)?;
        if let (Some(fetched), Some(fields)) = (fetched_bytes, json.as_object_mut()) {
            fields.insert("fetched_bytes".into(), fetched.into());
        }
        println!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        print!("{}", summary(&report));
        if let Some(fetched) = fetched_bytes {
            println!(
                "  fetched {:.1} MB of {:.1} MB from object storage",
                fetched as f64 / 1e6,
                report.input_bytes as f64 / 1e6
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(feature = "rerun")]
fn set_live(options: &mut ProcessOptions, args: &ProcessArgs) -> anyhow::Result<()> {
    use scanrig::export::RerunTarget;
    options.live = match (&args.connect, args.spawn) {
        (Some(addr), _) => Some(RerunTarget::Connect(addr.clone())),
        (None, true) => Some(RerunTarget::Spawn),
        (None, false) => None,
    };
    Ok(())
}

#[cfg(not(feature = "rerun"))]
fn set_live(_options: &mut ProcessOptions, args: &ProcessArgs) -> anyhow::Result<()> {
    if args.spawn || args.connect.is_some() {
        anyhow::bail!(
            "--spawn/--connect need the rerun viewer support this build was made without \
             (build with the default `rerun` feature)"
        );
    }
    Ok(())
}

/// The human summary: what was made, how much, how fast, where.
pub fn summary(report: &ProcessReport) -> String {
    let mut out = String::new();
    let mb = report.input_bytes as f64 / 1e6;
    out += &format!(
        "processed {} sweeps: {} points, {:.1} % coloured, {} camera frames used\n",
        report.sweeps,
        report.points,
        100.0 * report.coloured_fraction(),
        report.frames_used
    );
    out += &format!(
        "  {:.2} s for {:.1} MB of raw input ({:.1} MB/s, {:.0} k points/s); scan period {:.3} ms\n",
        report.elapsed_s,
        mb,
        mb / report.elapsed_s.max(1e-9),
        report.points_per_s() / 1e3,
        report.period_s * 1e3
    );
    let s = &report.stages;
    out += &format!(
        "  busy time per stage: first pass {:.2} s (hash beside it {:.2} s), read {:.2} s, build {:.2} s, fuse {:.2} s, write {:.2} s\n",
        s.first_pass, s.hash, s.read, s.build, s.fuse, s.write
    );
    let colour = &report.colour;
    out += &format!(
        "  colour: {} returns coloured, {} hidden from the camera, {} outside its image, {} without a frame near in time\n",
        colour.coloured, colour.occluded, colour.outside_image, colour.no_frame
    );
    let c = &report.counts;
    out += &format!(
        "  empty cells: {} error codes, {} out of range, {} veiling, {} outside the tilt record, {} servo unsettled\n",
        c.error_codes, c.out_of_range, c.veiling, c.outside_servo_record, c.servo_unsettled
    );
    out += &format!("  projection: {}\n", report.projection);
    let o = &report.outputs;
    out += &format!(
        "  {}  (Foxglove, ros2 bag play, rosbags)\n",
        o.processed.display()
    );
    if let Some(rrd) = &o.rrd {
        out += &format!("  {}  (rerun {})\n", rrd.display(), rrd.display());
    }
    out += &format!(
        "  {}/sweep_NNNN.ply  (CloudCompare, MeshLab, Open3D)\n",
        o.ply.display()
    );
    if let Some(pcd) = &o.pcd {
        out += &format!("  {}/sweep_NNNN.pcd  (PCL, Open3D)\n", pcd.display());
    }
    if let Some(depth) = &o.depth {
        out += &format!("  {}/sweep_NNNN.png  (16-bit depth, mm)\n", depth.display());
    }
    out
}
