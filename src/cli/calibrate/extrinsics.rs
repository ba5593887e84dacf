//! `scanrig calibrate extrinsics`: T_cam←rig (or the paper's eq. 4–5 model) from point
//! correspondences, given as a pairs CSV or found automatically from a recording's sweeps and
//! the pixels a user clicked, or from a checkerboard seen by both sensors; runs
//! [`scanrig::jobs::calibrate::extrinsics`] and prints its report.

use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::bail;
use clap::{ArgGroup, Args, ValueEnum};

use super::{CalibrationOutput, print_report, update_file};
use crate::cli::args::{CameraArg, SourceArgs};
use crate::cli::progress::StderrProgress;
use scanrig::jobs::calibrate::extrinsics::{
    self as job, BoardJob, BoardReport, ExtrinsicsOverlay, PairsJob, PairsReport, PairsSource,
    PaperReport, PoseEstimate, PoseReport, ProjectionReport, QualityReport,
};
use scanrig::jobs::target_extrinsics::TargetOptions;
use scanrig_calib::{self as calib, target::Sides};
use scanrig_sweep::SweepOptions;

/// The model to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ExtrinsicsModel {
    /// Full 6-DoF T_cam←rig through the camera model (PnP); without --intrinsics a full
    /// projection by DLT.
    Pinhole,
    /// The paper's translation-only per-axis eq. 4–5 (to reproduce its numbers).
    Paper,
}

#[derive(Debug, Args)]
#[command(
    group(ArgGroup::new("input").required(true).args(["pairs", "mcap"])),
    after_long_help = AFTER_HELP
)]
pub struct ExtrinsicsArgs {
    /// Correspondences: CSV with header `x,y,z,u,v` (rig-frame metres, raw-image pixels).
    #[arg(long, value_name = "FILE.csv")]
    pub pairs: Option<PathBuf>,
    /// A recording: with --corners, of the calibration boxes (3D corners extracted from its
    /// sweeps automatically); with --board, of a checkerboard held still in several poses
    /// (several parts of one recording allowed).
    #[arg(long, value_name = "FILE", num_args = 1..)]
    pub mcap: Vec<PathBuf>,
    #[command(flatten)]
    pub endpoint: crate::cli::dataset::EndpointArgs,
    /// With --mcap: calibrate from a checkerboard of COLSxROWS inner corners seen by both
    /// sensors (point-to-plane over all still poses); needs --square.
    #[arg(long, value_name = "COLSxROWS", value_parser = super::intrinsics::parse_board,
          requires_all = ["mcap", "square"], conflicts_with = "corners")]
    pub board: Option<calib::BoardSize>,
    /// With --board: side of one square, metres.
    #[arg(long, value_name = "METRES", requires = "board")]
    pub square: Option<f64>,
    /// With --board: point-to-plane only, leaving out where the scan lines cross the
    /// board's sides (for a board in a frame or clamps, or with sides that are not straight).
    #[arg(long, requires = "board")]
    pub ignore_board_sides: bool,
    /// With --board: refine the intrinsics jointly with the extrinsics (every pose's board
    /// corners join the fit, its board pose a parameter) and write them into [camera].
    #[arg(long, requires = "board")]
    pub refine_intrinsics: bool,
    /// With --mcap: CSV with header `u,v`, the raw-image pixels of box corners clicked in a
    /// frame taken while the scene was still.
    #[arg(long, value_name = "PIXELS.csv", requires = "mcap")]
    pub corners: Option<PathBuf>,
    /// With --mcap: the calibration used to rebuild the sweeps and to cast each clicked
    /// pixel's sight line (default: the -o file if it exists, else the nominal rig).
    #[arg(long, value_name = "FILE", requires = "mcap")]
    pub calibration: Option<PathBuf>,
    /// With --mcap: write the correspondences used (x,y,z,u,v) to this CSV.
    #[arg(long, value_name = "FILE.csv", requires = "mcap")]
    pub write_pairs: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = ExtrinsicsModel::Pinhole)]
    pub model: ExtrinsicsModel,
    /// Camera intrinsics: a scanrig calibration (.toml), an OpenCV YAML or a ROS
    /// camera_info YAML. Without it the pinhole model estimates a full projection (DLT, no
    /// distortion) and writes its K into [camera] too.
    #[arg(long, value_name = "FILE")]
    pub intrinsics: Option<PathBuf>,
    /// RANSAC inlier threshold, px [default: 8 with --pairs (OpenCV's, for hand-picked
    /// pairs), 4 with --mcap (extracted corners are better than that, and a corner of
    /// another box on the same sight line can be within 8 px of a slightly bent pose)].
    #[arg(long, value_name = "PX")]
    pub inlier_px: Option<f64>,
    /// Huber scale of the refinement, px (0: plain least squares).
    #[arg(long, default_value_t = 2.0, value_name = "PX")]
    pub huber_px: f64,
    /// The camera image the pixels were taken from, for --overlay (and its size for the
    /// DLT model's [camera]).
    #[arg(long, value_name = "IMAGE")]
    pub image: Option<PathBuf>,
    /// With --pairs or --corners: draw the picked and the reprojected pixels on --image
    /// into this folder.
    #[arg(long, value_name = "DIR", requires = "image", conflicts_with = "board")]
    pub overlay: Option<PathBuf>,
    /// With --mcap: the laser and tilt sources the sweeps are rebuilt from.
    #[command(flatten)]
    pub sources: SourceArgs,
    /// With --mcap.
    #[command(flatten)]
    pub camera: CameraArg,
    #[command(flatten)]
    pub output: CalibrationOutput,
}

const AFTER_HELP: &str = "\
Inputs:
  --pairs FILE.csv            correspondences picked by any means (x,y,z,u,v).
  --mcap FILE --board COLSxROWS --square M
                              a checkerboard held still for at least one whole sweep in each
                              of several poses (tilted in different directions): the camera
                              gives each pose's board plane (corners detected, PnP with the
                              intrinsics of --intrinsics or --calibration), the sweep gives
                              the laser points on the board (found automatically), and
                              T_cam<-rig is fitted to put every board point on its plane
                              and, where a scan line leaves the board, that crossing on the
                              board's side (Huber over all poses; the sides' distance
                              beyond the printed squares is fitted too, one for all four)
                              -> [camera_from_rig], method target-planes+sides+lm
                              (target-planes+lm with --ignore-board-sides, or when too few
                              lines cross the sides). Where the board was also carried
                              about (towards and away from the rig while the laser swept
                              it), the camera-laser time offset that puts every return on
                              the board of its instant -> [camera] time_offset_s.
  --mcap FILE --corners PIXELS.csv
                              click the box corners in a camera frame (u,v) only; for each
                              pixel the tool casts its sight line through --calibration
                              (nominal is close enough: it passes within centimetres of the
                              corner), fits planes by RANSAC to the laser points of all sweeps
                              within 0.25 m of that line (faces vertical or horizontal within
                              20 deg), and takes the meeting point of three mutually
                              orthogonal planes that all reach it, else of two and where one
                              ends, else where two sides of one face's outline meet (a top
                              seen alone). The pose PnP solves from these re-draws every sight
                              line and the corners are looked for again, the gate a third as
                              wide. A click with no such corner nearby, or one the sweeps
                              found one by one disagree on by more than 5 cm, is reported
                              and skipped; the PnP RANSAC and a leave-one-out check then
                              reject any pair that disagrees with the rest. --write-pairs
                              saves what was used, to inspect or to re-run with --pairs.

Models:
  pinhole (default)  with --intrinsics: PnP (DLT/homography start in RANSAC, then Huber LM
                     through the full lens model) -> [camera_from_rig], method pnp-ransac+lm.
                     without: normalized DLT projection, LM without distortion, decomposed
                     into K, R, t -> [camera] and [camera_from_rig], method dlt+lm.
  paper              eq. 4-5 per axis by least squares -> [paper_model], method paper-eq4-5.

Every fit reports mean/RMS/max reprojection error, the leave-one-out error (each point
predicted by a fit without it) and one standard deviation per parameter.";

pub fn run(args: &ExtrinsicsArgs) -> anyhow::Result<ExitCode> {
    crate::cli::remote::open_urls(&args.mcap, &args.endpoint)?;
    let progress = StderrProgress::lines();
    let output = &args.output;
    if let (Some(size), Some(square_m)) = (args.board, args.square) {
        let job = board_job(args, scanrig::jobs::calibrate::board(size, square_m)?);
        let report = update_file(output, |file| {
            job::calibrate_from_board(&job, file, &progress)
        })?;
        return print_report(output, &report, |r| {
            format!("{}wrote {}\n", board_summary(r), output.output.display())
        });
    }
    let job = pairs_job(args)?;
    let report = update_file(output, |file| {
        job::calibrate_from_pairs(&job, file, &progress)
    })?;
    print_report(output, &report, |r| {
        let summary = match r {
            PairsReport::Paper(r) => paper_summary(r),
            PairsReport::Pose(r) => pose_summary(r),
            PairsReport::Projection(r) => projection_summary(r),
        };
        format!("{summary}wrote {}\n", output.output.display())
    })
}

/// The job of `--mcap --board`.
fn board_job(args: &ExtrinsicsArgs, board: calib::Board) -> BoardJob {
    let mut sweep = SweepOptions::default();
    args.sources.apply(&mut sweep);
    BoardJob {
        recording: args.mcap.clone(),
        options: TargetOptions {
            sweep,
            camera_topic: args.camera.topic.clone(),
            sides: if args.ignore_board_sides {
                Sides::Ignore
            } else {
                Sides::Use
            },
            refine_intrinsics: args.refine_intrinsics,
            ..TargetOptions::new(board)
        },
        intrinsics: args.intrinsics.clone(),
        calibration: args.calibration.clone(),
    }
}

/// The correspondence job of `--pairs` or `--mcap --corners`.
fn pairs_job(args: &ExtrinsicsArgs) -> anyhow::Result<PairsJob> {
    let source = match &args.pairs {
        Some(path) => PairsSource::Csv(path.clone()),
        None => {
            let Some(pixels) = &args.corners else {
                bail!("--mcap needs --corners PIXELS.csv (the clicked box corners)");
            };
            PairsSource::ClickedCorners {
                recording: args.mcap.clone(),
                pixels: pixels.clone(),
                write_pairs: args.write_pairs.clone(),
            }
        }
    };
    // clap makes --overlay require --image.
    let overlay = args
        .overlay
        .clone()
        .zip(args.image.clone())
        .map(|(dir, image)| ExtrinsicsOverlay { image, dir });
    let mut sweep = SweepOptions::default();
    args.sources.apply(&mut sweep);
    Ok(PairsJob {
        source,
        model: match args.model {
            ExtrinsicsModel::Pinhole => job::ExtrinsicsModel::Pinhole,
            ExtrinsicsModel::Paper => job::ExtrinsicsModel::Paper,
        },
        intrinsics: args.intrinsics.clone(),
        calibration: args.calibration.clone(),
        inlier_px: args.inlier_px,
        huber_px: args.huber_px,
        image: args.image.clone(),
        overlay,
        sweep,
        camera_topic: args.camera.topic.clone(),
    })
}

fn quality_lines(q: &QualityReport) -> String {
    format!(
        "  reprojection error: mean {:.3} px, RMS {:.3} px, max {:.3} px\n  \
         leave-one-out:      mean {:.3} px, RMS {:.3} px, max {:.3} px\n",
        q.mean_px, q.rms_px, q.max_px, q.loo_mean_px, q.loo_rms_px, q.loo_max_px
    )
}

fn paper_summary(report: &PaperReport) -> String {
    let row = |c: &[f64; 4], s: &[f64; 4]| {
        c.iter()
            .zip(s)
            .map(|(c, s)| format!("{c:.2} ± {s:.2}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    format!(
        "paper model (eq. 4-5, per axis, least squares) from {} pairs\n  \
         cx = [{}]\n  cy = [{}]\n  (paper: cx = [111.2 479.1 254.7 39.0], cy = [175.8 550.4 235.3 19.8]; \
         mm, px, px, mm; ± one std dev)\n{}",
        report.points,
        row(&report.paper_cx, &report.paper_cx_std_dev),
        row(&report.paper_cy, &report.paper_cy_std_dev),
        quality_lines(&report.quality)
    )
}

fn pose_lines(pose: &PoseEstimate) -> String {
    let (q, t) = (pose.rotation_xyzw, pose.translation_m);
    let (rot_sd, t_sd) = (pose.rotation_std_dev_deg, pose.translation_std_dev_m);
    format!(
        "  rotation_xyzw = [{:.6}, {:.6}, {:.6}, {:.6}]  (± [{:.3}, {:.3}, {:.3}] deg)\n  \
         translation_m = [{:.4}, {:.4}, {:.4}]  (± [{:.4}, {:.4}, {:.4}] m)\n",
        q[0],
        q[1],
        q[2],
        q[3],
        rot_sd[0],
        rot_sd[1],
        rot_sd[2],
        t[0],
        t[1],
        t[2],
        t_sd[0],
        t_sd[1],
        t_sd[2],
    )
}

fn pose_summary(report: &PoseReport) -> String {
    let outliers = &report.outliers;
    format!(
        "T_cam<-rig by PnP (RANSAC + Huber LM, full lens model) from {} of {} pairs{}\n{}{}",
        report.points - outliers.len(),
        report.points,
        if outliers.is_empty() {
            String::new()
        } else {
            format!(" (rejected: {outliers:?})")
        },
        pose_lines(&report.pose),
        quality_lines(&report.quality)
    )
}

fn projection_summary(report: &ProjectionReport) -> String {
    let [sfx, sfy, scx, scy, sskew] = report.k_std_dev_px;
    format!(
        "no --intrinsics: full projection by DLT + LM (no lens distortion) from {} pairs;\n  \
         K is fitted to these pairs, not a camera calibration — pass --intrinsics for the full model\n  \
         fx = {:.1} ± {sfx:.1}, fy = {:.1} ± {sfy:.1}, cx = {:.1} ± {scx:.1}, cy = {:.1} ± {scy:.1}, skew = {:.2} ± {sskew:.2} px\n{}{}",
        report.points,
        report.fx,
        report.fy,
        report.cx,
        report.cy,
        report.skew,
        pose_lines(&report.pose),
        quality_lines(&report.quality)
    )
}

fn board_summary(report: &BoardReport) -> String {
    let mut out = format!(
        "target extrinsics from {} still board poses ({} board points): point-to-plane RMS {:.1} mm, max {:.1} mm\n{}",
        report.poses.len(),
        report.board_points,
        report.rms_m * 1e3,
        report.max_m * 1e3,
        pose_lines(&report.pose)
    );
    let _ = writeln!(out, "{}", report.sides_note);
    if let Some(r) = &report.intrinsics {
        let sd = |name: &str| r.std_dev.get(name).copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            out,
            "intrinsics refined with it: fx {:.2} ± {:.2}, fy {:.2} ± {:.2}, cx {:.2} ± {:.2}, \
             cy {:.2} ± {:.2} px; corners' reprojection RMS {:.3} px",
            r.fx,
            sd("fx"),
            r.fy,
            sd("fy"),
            r.cx,
            sd("cx"),
            r.cy,
            sd("cy"),
            r.rms_px
        );
    }
    let _ = writeln!(out, "{}", report.time_offset.note);
    out
}
