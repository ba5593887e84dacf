//! `scanrig calibrate intrinsics --images DIR | --mcap FILE --board COLSxROWS --square M -o CALIB`:
//! runs [`scanrig::jobs::calibrate::intrinsics`] and prints its report.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use super::{CalibrationOutput, print_report, update_file};
use crate::cli::progress::StderrProgress;
use scanrig::jobs::calibrate::intrinsics::{
    ImageSource, IntrinsicsJob, IntrinsicsReport, calibrate_intrinsics,
};
use scanrig_calib::BoardSize;
use scanrig_calib::intrinsics::DISTORTION_NAMES;

#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("source").required(true).args(["images", "mcap"])))]
pub struct IntrinsicsArgs {
    /// A folder of PNG/JPEG images of the checkerboard (every file is used, by name order).
    #[arg(long, value_name = "DIR")]
    pub images: Option<PathBuf>,
    /// A recording: frames of /camera/image_raw or /camera/image_raw/compressed (or the
    /// --camera topic), one per still board pose (the sharpest), up to --max-views spread
    /// over positions and tilts.
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// With --mcap: take the frames from this image topic (sensor_msgs/Image rgb8, bgr8,
    /// mono8, bayer_*8, or CompressedImage JPEG/PNG), e.g. a ROS camera driver's
    /// /usb_cam/image_raw.
    #[arg(long = "camera", value_name = "TOPIC", requires = "mcap")]
    pub camera_topic: Option<String>,
    #[command(flatten)]
    pub endpoint: crate::cli::dataset::EndpointArgs,
    /// Inner corners of the board, COLSxROWS (8x6 for a board of 9×7 squares).
    #[arg(long, value_name = "COLSxROWS", value_parser = parse_board)]
    pub board: BoardSize,
    /// Side of one square, metres.
    #[arg(long, value_name = "METRES")]
    pub square: f64,
    /// Views to calibrate from at most (recordings).
    #[arg(long, default_value_t = 30)]
    pub max_views: usize,
    /// Look at a recording's frames this far apart at least, seconds (detection costs time;
    /// a pose held still for a second still gets several looks).
    #[arg(long, default_value_t = 0.2)]
    pub frame_step_s: f64,
    /// Write each view with its detected and reprojected corners into this folder.
    #[arg(long, value_name = "DIR")]
    pub overlay: Option<PathBuf>,
    #[command(flatten)]
    pub output: CalibrationOutput,
}

pub(super) fn parse_board(text: &str) -> Result<BoardSize, String> {
    BoardSize::parse(text).ok_or_else(|| {
        format!("expected inner corners as COLSxROWS (e.g. 8x6, both ≥ 2), got {text:?}")
    })
}

pub fn run(args: &IntrinsicsArgs) -> anyhow::Result<ExitCode> {
    crate::cli::remote::open_urls(&args.mcap, &args.endpoint)?;
    let source = match (&args.images, &args.mcap) {
        (Some(dir), _) => ImageSource::Folder(dir.clone()),
        (None, Some(path)) => ImageSource::Recording {
            path: path.clone(),
            camera_topic: args.camera_topic.clone(),
            max_views: args.max_views,
            frame_step_s: args.frame_step_s,
        },
        (None, None) => anyhow::bail!("give --images DIR or --mcap FILE"),
    };
    let job = IntrinsicsJob {
        source,
        board: scanrig::jobs::calibrate::board(args.board, args.square)?,
        overlay: args.overlay.clone(),
    };
    let progress = StderrProgress::lines();
    let report = update_file(&args.output, |file| {
        calibrate_intrinsics(&job, file, &progress)
    })?;
    print_report(&args.output, &report, summary)
}

fn summary(report: &IntrinsicsReport) -> String {
    let sd = |name: &str| report.std_dev.get(name).copied().unwrap_or(f64::NAN);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "camera intrinsics (zhang+lm, plumb_bob), {}x{}, ± one standard deviation:",
        report.width, report.height
    );
    let _ = writeln!(
        out,
        "  fx {:10.3} ± {:.3} px    fy {:10.3} ± {:.3} px",
        report.fx,
        sd("fx"),
        report.fy,
        sd("fy")
    );
    let _ = writeln!(
        out,
        "  cx {:10.3} ± {:.3} px    cy {:10.3} ± {:.3} px",
        report.cx,
        sd("cx"),
        report.cy,
        sd("cy")
    );
    for (name, v) in DISTORTION_NAMES.iter().zip(report.distortion) {
        let _ = writeln!(out, "  {name} {v:12.6} ± {:.6}", sd(name));
    }
    let _ = writeln!(
        out,
        "reprojection error over {} views: mean {:.3} px, RMS {:.3} px, max {:.3} px",
        report.views_used, report.mean_px, report.rms_px, report.max_px
    );
    for v in &report.views {
        let _ = writeln!(
            out,
            "  {:<32} RMS {:.3} px  max {:.3} px{}",
            v.name,
            v.rms_px,
            v.max_px,
            if v.used { "" } else { "  REJECTED (outlier)" }
        );
    }
    let without = &report.images_without_board;
    if !without.is_empty() {
        let _ = writeln!(out, "no board found in {} images:", without.len());
        for image in report.images.iter().filter(|i| !i.found) {
            let reason = image.rejection.as_ref().map_or("", |r| r.message.as_str());
            let _ = writeln!(out, "  {:<32} {reason}", image.name);
        }
    }
    let _ = writeln!(
        out,
        "wrote [camera] and [estimation.camera] to {}",
        report.output.display()
    );
    out
}
