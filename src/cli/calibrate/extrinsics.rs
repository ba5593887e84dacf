//! `scanrig calibrate extrinsics`: T_cam←rig (or the paper's eq. 4–5 model) from point
//! correspondences, given as a pairs CSV or found automatically from a recording's sweeps and
//! the pixels a user clicked.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::SystemTime;

use anyhow::{Context, bail};
use clap::{ArgGroup, Args, ValueEnum};
use serde_json::{Value, json};

use super::{CalibrationOutput, update_calibration};
use scanrig_calib::{
    self as calib, ClickOutcome, CornerOptions, Correspondence, FitQuality, Loss, PaperFit,
    PnpOptions, PoseFit, ProjectionFit,
};
use scanrig_core::geometry::RigCamera;
use scanrig_core::rig::{
    Calibration, CameraModel, Estimation, InputFile, Section, pose_std_dev, rfc3339_utc,
};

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
    if let (Some(size), Some(square_m)) = (args.board, args.square) {
        return run_target(args, calib::Board { size, square_m });
    }
    let mut inputs = Vec::new();
    let pairs = if let Some(path) = &args.pairs {
        inputs.push(InputFile::from_path(path)?);
        calib::read_pairs(path)?
    } else {
        corner_pairs(args, &mut inputs)?
    };
    let intrinsics = match &args.intrinsics {
        Some(path) => {
            inputs.push(InputFile::from_path(path)?);
            Some(load_intrinsics(path)?)
        }
        None => None,
    };
    let loss = if args.huber_px > 0.0 {
        Loss::Huber {
            scale: args.huber_px,
        }
    } else {
        Loss::Squared
    };
    let date = rfc3339_utc(SystemTime::now());
    let (summary, json, drawn) = match (args.model, intrinsics) {
        (ExtrinsicsModel::Paper, _) => {
            let fit = calib::fit_paper_model(&pairs)?;
            let estimation = estimation(
                "paper-eq4-5",
                &date,
                &inputs,
                &fit.quality,
                paper_std(&fit),
                "",
            );
            update_calibration(&args.output.output, |c| {
                c.paper_model = Some(fit.model);
                c.estimation.insert(Section::PaperModel, estimation);
            })?;
            let drawn: Vec<_> = pairs
                .iter()
                .map(|p| {
                    (
                        p.pixel,
                        fit.model.project(calib::rig_to_paper_mm(p.point_m)),
                    )
                })
                .collect();
            (paper_summary(&fit, pairs.len()), paper_json(&fit), drawn)
        }
        (ExtrinsicsModel::Pinhole, Some(camera)) => {
            let options = PnpOptions {
                inlier_px: args.inlier_px.unwrap_or(if args.pairs.is_some() {
                    PnpOptions::default().inlier_px
                } else {
                    calib::EXTRACTED_CORNER_INLIER_PX
                }),
                loss,
                ..PnpOptions::default()
            };
            let fit = calib::solve_pnp(&pairs, &camera, &options)?;
            let mut notes = format!("intrinsics from {}", intrinsics_name(args));
            if !fit.outliers().is_empty() {
                notes += &format!(
                    "; rejected pairs (RANSAC or leave-one-out) {:?}",
                    fit.outliers()
                );
            }
            let estimation = estimation(
                "pnp-ransac+lm",
                &date,
                &inputs,
                &fit.quality,
                pose_std_dev(fit.rotation_std_deg, fit.translation_std_m),
                &notes,
            );
            update_calibration(&args.output.output, |c| {
                c.camera_from_rig = fit.camera_from_rig;
                c.estimation.insert(Section::CameraFromRig, estimation);
            })?;
            let rig_camera = RigCamera {
                model: camera,
                camera_from_rig: fit.camera_from_rig,
            };
            let drawn: Vec<_> = pairs
                .iter()
                .map(|p| (p.pixel, rig_camera.project(p.point_m)))
                .collect();
            (pose_summary(&fit, pairs.len()), pose_json(&fit), drawn)
        }
        (ExtrinsicsModel::Pinhole, None) => {
            let size = image_size(args)?;
            let fit = calib::fit_projection(&pairs, size, loss)?;
            let notes = "no intrinsics given: full projection by DLT + LM without distortion; \
                         [camera] holds its K (skew dropped, distortion zero)";
            let (std_cam, std_pose) = projection_std(&fit);
            let e_pose = estimation("dlt+lm", &date, &inputs, &fit.quality, std_pose, notes);
            let e_cam = estimation("dlt+lm", &date, &inputs, &fit.quality, std_cam, notes);
            update_calibration(&args.output.output, |c| {
                c.camera = CameraModel {
                    time_offset_s: c.camera.time_offset_s,
                    ..fit.camera
                };
                c.camera_from_rig = fit.camera_from_rig;
                c.estimation.insert(Section::CameraFromRig, e_pose);
                c.estimation.insert(Section::Camera, e_cam);
            })?;
            let rig_camera = RigCamera {
                model: fit.camera,
                camera_from_rig: fit.camera_from_rig,
            };
            let drawn: Vec<_> = pairs
                .iter()
                .map(|p| (p.pixel, rig_camera.project(p.point_m)))
                .collect();
            (
                projection_summary(&fit, pairs.len()),
                projection_json(&fit),
                drawn,
            )
        }
    };
    if let Some(dir) = &args.output.overlay {
        write_overlay(args, dir, &drawn)?;
    }
    if args.output.json {
        println!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        print!("{summary}");
        println!("wrote {}", args.output.output.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// `--mcap --board`: T_cam←rig from checkerboard poses seen by both sensors.
fn run_target(args: &ExtrinsicsArgs, board: calib::Board) -> anyhow::Result<ExitCode> {
    use scanrig::jobs::target_extrinsics::{TargetOptions, calibrate_target};
    use scanrig_calib::target::Sides;
    if !(board.square_m.is_finite() && board.square_m > 0.0) {
        bail!(
            "--square must be a positive length in metres, got {}",
            board.square_m
        );
    }
    let mut inputs = Vec::new();
    for path in &args.mcap {
        inputs.push(InputFile::from_path(path)?);
    }
    let mut calibration = start_calibration(args)?;
    if let Some(path) = &args.intrinsics {
        inputs.push(InputFile::from_path(path)?);
        calibration.camera = load_intrinsics(path)?;
    }
    let reader = scanrig_log::LogReader::open(&args.mcap)?;
    let options = TargetOptions {
        sides: if args.ignore_board_sides {
            Sides::Ignore
        } else {
            Sides::Use
        },
        refine_intrinsics: args.refine_intrinsics,
        ..TargetOptions::new(board)
    };
    let report = calibrate_target(&reader, &calibration, &options)?;
    let fit = &report.fit;
    let sides_note = match &fit.edges {
        Some(e) => format!(
            "board sides {:.1} ± {:.1} mm beyond the printed squares, {} crossings (RMS {:.1} \
             mm)",
            e.offset_m * 1e3,
            e.offset_std_m * 1e3,
            e.residuals_m.len(),
            scanrig_calib::residual_stats(&e.residuals_m, "m").rms * 1e3
        ),
        None if args.ignore_board_sides => "board sides ignored (--ignore-board-sides)".into(),
        None => "board sides not used: too few scan lines cross them".into(),
    };
    let old_offset_s = calibration.camera.time_offset_s;
    let (time_offset_s, time_offset_json, time_offset_note) = match &report.time_offset {
        Some(Ok(t)) => {
            let offset_s = old_offset_s + t.correction_s;
            let note = format!(
                "camera-laser time offset from the moving board: {:.2} ± {:.2} ms ({:+.2} ms on \
                 {:.2} ms; {} returns in {} frame intervals)",
                offset_s * 1e3,
                t.std_dev_s * 1e3,
                t.correction_s * 1e3,
                old_offset_s * 1e3,
                t.returns,
                t.intervals
            );
            let json = json!({
                "estimated": true,
                "time_offset_s": offset_s,
                "correction_s": t.correction_s,
                "std_dev_s": t.std_dev_s,
                "returns": t.returns,
                "frame_intervals": t.intervals,
                "note": note,
            });
            (offset_s, json, note)
        }
        other => {
            // Every pose is a sweep the board stood still through, so where each sensor saw
            // it does not depend on when.
            let why = match other {
                Some(Err(e)) => e.to_string(),
                _ => "not observable: the board never moved in the frames looked at (still \
                      poses cannot show it; carry the board through the sweep)"
                    .to_string(),
            };
            let note = format!(
                "camera-laser time offset: {why}; [camera] time_offset_s stays {old_offset_s} s"
            );
            let json = json!({
                "estimated": false,
                "time_offset_s": old_offset_s,
                "note": note,
            });
            (old_offset_s, json, note)
        }
    };
    let notes = format!(
        "{} board, {} m squares; {} still poses (sweeps {:?}) of {} sweeps; board points per \
         pose {:?}; {sides_note}; {time_offset_note}; intrinsics from {}",
        board.size,
        board.square_m,
        report.poses.len(),
        report.poses.iter().map(|p| p.sweep).collect::<Vec<_>>(),
        report.sweeps,
        fit.points_per_pose,
        intrinsics_name(args)
    );
    let camera_estimation = report.camera_estimation(inputs.clone(), notes.clone());
    let estimation = report.estimation(inputs, notes);
    let (residuals, std_dev) = (estimation.residuals.clone(), estimation.std_dev.clone());
    update_calibration(&args.output.output, |c| {
        c.camera_from_rig = fit.camera_from_rig;
        c.estimation.insert(Section::CameraFromRig, estimation);
        if let (Some(refined), Some(e)) = (&fit.camera, camera_estimation) {
            c.camera = refined.model;
            c.estimation.insert(Section::Camera, e);
        }
        c.camera.time_offset_s = time_offset_s;
    })?;
    let refined_json = fit.camera.as_ref().map(|r| {
        let errors = scanrig_calib::residual_stats(&r.errors_px, "px");
        json!({
            "fx": r.model.fx,
            "fy": r.model.fy,
            "cx": r.model.cx,
            "cy": r.model.cy,
            "distortion": r.model.distortion,
            "std_dev": r.std_dev.by_name(),
            "mean_px": errors.mean,
            "rms_px": errors.rms,
            "max_px": errors.max,
        })
    });
    if args.output.json {
        let json = json!({
            "model": "pinhole",
            "method": report.method(),
            "rotation_xyzw": fit.camera_from_rig.rotation_xyzw,
            "translation_m": fit.camera_from_rig.translation_m,
            "rotation_std_dev_deg": fit.rotation_std_deg,
            "translation_std_dev_m": fit.translation_std_m,
            "std_dev": std_dev,
            "rms_m": residuals.rms,
            "mean_m": residuals.mean,
            "max_m": residuals.max,
            "poses": report.poses,
            "points_per_pose": fit.points_per_pose,
            "board_sides": fit.edges.as_ref().map(|e| json!({
                "offset_m": e.offset_m,
                "offset_std_dev_m": e.offset_std_m,
                "crossings_per_pose": e.per_pose,
                "rms_m": scanrig_calib::residual_stats(&e.residuals_m, "m").rms,
            })),
            "intrinsics": refined_json,
            "frames_looked": report.frames_looked,
            "frames_with_board": report.frames_with_board,
            "time_offset": time_offset_json,
        });
        println!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        print!(
            "target extrinsics from {} still board poses ({} board points): point-to-plane RMS {:.1} mm, max {:.1} mm\n{}",
            report.poses.len(),
            fit.residuals_m.len(),
            residuals.rms * 1e3,
            residuals.max * 1e3,
            pose_lines(
                &fit.camera_from_rig,
                fit.rotation_std_deg,
                fit.translation_std_m
            )
        );
        println!("{sides_note}");
        if let Some(r) = &fit.camera {
            let errors = scanrig_calib::residual_stats(&r.errors_px, "px");
            println!(
                "intrinsics refined with it: fx {:.2} ± {:.2}, fy {:.2} ± {:.2}, cx {:.2} ± {:.2}, \
                 cy {:.2} ± {:.2} px; corners' reprojection RMS {:.3} px",
                r.model.fx,
                r.std_dev.fx,
                r.model.fy,
                r.std_dev.fy,
                r.model.cx,
                r.std_dev.cx,
                r.model.cy,
                r.std_dev.cy,
                errors.rms
            );
        }
        println!("{time_offset_note}");
        println!("wrote {}", args.output.output.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// The calibration to start from: --calibration, else the -o file if it exists, else the
/// nominal rig.
fn start_calibration(args: &ExtrinsicsArgs) -> anyhow::Result<Calibration> {
    Ok(match &args.calibration {
        Some(path) => Calibration::load(path)?,
        None if args.output.output.exists() => Calibration::load(&args.output.output)?,
        None => Calibration::nominal(),
    })
}

/// Reads intrinsics from a scanrig calibration (TOML) or a ROS / OpenCV YAML.
fn load_intrinsics(path: &Path) -> anyhow::Result<CameraModel> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    let camera = match ext.as_deref() {
        Some("yaml" | "yml") => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading {}", path.display()))?;
            if text.starts_with("%YAML") || text.contains("opencv-matrix") {
                CameraModel::load_opencv_yaml(path)?
            } else {
                CameraModel::load_ros_yaml(path)?
            }
        }
        _ => Calibration::load(path)?.camera,
    };
    Ok(camera)
}

fn intrinsics_name(args: &ExtrinsicsArgs) -> String {
    args.intrinsics
        .as_deref()
        .and_then(Path::file_name)
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
}

/// The image size for the DLT model's camera: the --image's, else the -o file's camera's.
fn image_size(args: &ExtrinsicsArgs) -> anyhow::Result<[u32; 2]> {
    if let Some(path) = &args.image {
        let (w, h) = image::image_dimensions(path)
            .with_context(|| format!("reading the size of {}", path.display()))?;
        return Ok([w, h]);
    }
    let path = &args.output.output;
    let camera = if path.exists() {
        Calibration::load(path)?.camera
    } else {
        CameraModel::nominal()
    };
    Ok([camera.width, camera.height])
}

/// The --mcap --corners flow (see the long help).
fn corner_pairs(
    args: &ExtrinsicsArgs,
    inputs: &mut Vec<InputFile>,
) -> anyhow::Result<Vec<Correspondence>> {
    let Some(corners_path) = &args.corners else {
        bail!("--mcap needs --corners PIXELS.csv (the clicked box corners)");
    };
    let pixels = calib::pairs::read_pixels(corners_path)?;
    inputs.push(InputFile::from_path(corners_path)?);
    for path in &args.mcap {
        inputs.push(InputFile::from_path(path)?);
    }
    let calibration = start_calibration(args)?;
    let reader = scanrig_log::LogReader::open(&args.mcap)?;
    let reconstruction = scanrig_sweep::reconstruct(
        &reader,
        &calibration,
        &scanrig_sweep::SweepOptions::default(),
    )?;
    let clouds: Vec<&scanrig_sweep::OrganizedSweep> =
        reconstruction.sweeps.iter().map(|s| &s.cloud).collect();
    let returns = calib::SweepReturns::of(&clouds);
    if returns.is_empty() {
        bail!("the recording has no laser points in any sweep");
    }
    let camera = RigCamera::from_calibration(&calibration);
    let pnp = PnpOptions {
        inlier_px: args.inlier_px.unwrap_or(calib::EXTRACTED_CORNER_INLIER_PX),
        ..PnpOptions::default()
    };
    let found =
        calib::find_clicked_corners(&returns, &pixels, &camera, &CornerOptions::default(), &pnp);
    for (i, (outcome, pixel)) in found.outcomes.iter().zip(&pixels).enumerate() {
        match outcome {
            ClickOutcome::Found(_) => {}
            ClickOutcome::OutsideLens => {
                eprintln!("corner {i} at {pixel:?}: outside the lens model, skipped")
            }
            ClickOutcome::Duplicate { of } => eprintln!(
                "corner {i} at {pixel:?}: the same 3D corner as an earlier click ({of}), skipped"
            ),
            ClickOutcome::Missed(e) => eprintln!("corner {i} at {pixel:?}: {e}; skipped"),
        }
    }
    let pairs = found.pairs(&pixels);
    eprintln!(
        "{} of {} clicked corners found in {} sweeps{}",
        pairs.len(),
        pixels.len(),
        clouds.len(),
        if found.reseeded {
            " (sight lines re-drawn through the pose of a first round)"
        } else {
            ""
        }
    );
    if let Some(path) = &args.write_pairs {
        calib::write_pairs(path, &pairs)?;
    }
    Ok(pairs)
}

fn estimation(
    method: &str,
    date: &str,
    inputs: &[InputFile],
    quality: &FitQuality,
    std_dev: BTreeMap<String, f64>,
    notes: &str,
) -> Estimation {
    Estimation {
        method: method.into(),
        date: date.into(),
        notes: format!(
            "{notes}{}leave-one-out error mean {:.3} px, RMS {:.3} px, max {:.3} px over {} points",
            if notes.is_empty() { "" } else { "; " },
            quality.loo.mean,
            quality.loo.rms,
            quality.loo.max,
            quality.errors_px.len()
        ),
        inputs: inputs.to_vec(),
        residuals: quality.residuals.clone(),
        std_dev,
    }
}

fn paper_std(fit: &PaperFit) -> BTreeMap<String, f64> {
    let mut m = BTreeMap::new();
    for i in 0..4 {
        m.insert(format!("cx{}", i + 1), fit.std_dev_cx[i]);
        m.insert(format!("cy{}", i + 1), fit.std_dev_cy[i]);
    }
    m
}

fn projection_std(fit: &ProjectionFit) -> (BTreeMap<String, f64>, BTreeMap<String, f64>) {
    let s = &fit.std_dev;
    let camera = BTreeMap::from([
        ("fx".to_string(), s.fx),
        ("fy".to_string(), s.fy),
        ("cx".to_string(), s.cx),
        ("cy".to_string(), s.cy),
        ("skew".to_string(), s.skew),
    ]);
    (camera, pose_std_dev(s.rotation_deg, s.translation_m))
}

fn quality_json(q: &FitQuality) -> Value {
    json!({
        "mean_px": q.residuals.mean,
        "rms_px": q.residuals.rms,
        "max_px": q.residuals.max,
        "loo_mean_px": q.loo.mean,
        "loo_rms_px": q.loo.rms,
        "loo_max_px": q.loo.max,
        "errors_px": q.errors_px,
        "loo_errors_px": q.loo_errors_px,
    })
}

fn merge(mut a: Value, b: Value) -> Value {
    if let (Some(a), Value::Object(b)) = (a.as_object_mut(), b) {
        a.extend(b);
    }
    a
}

fn paper_json(fit: &PaperFit) -> Value {
    merge(
        json!({
            "model": "paper",
            "method": "paper-eq4-5",
            "paper_cx": fit.model.cx,
            "paper_cy": fit.model.cy,
            "paper_cx_std_dev": fit.std_dev_cx,
            "paper_cy_std_dev": fit.std_dev_cy,
            "std_dev": paper_std(fit),
            "points": fit.quality.errors_px.len(),
        }),
        quality_json(&fit.quality),
    )
}

fn pose_json(fit: &PoseFit) -> Value {
    merge(
        json!({
            "model": "pinhole",
            "method": "pnp-ransac+lm",
            "rotation_xyzw": fit.camera_from_rig.rotation_xyzw,
            "translation_m": fit.camera_from_rig.translation_m,
            "rotation_std_dev_deg": fit.rotation_std_deg,
            "translation_std_dev_m": fit.translation_std_m,
            "std_dev": pose_std_dev(fit.rotation_std_deg, fit.translation_std_m),
            "points": fit.inliers.len(),
            "inliers": fit.quality.errors_px.len(),
            "outliers": fit.outliers(),
            "planar": fit.planar,
        }),
        quality_json(&fit.quality),
    )
}

fn projection_json(fit: &ProjectionFit) -> Value {
    let (cam, pose) = projection_std(fit);
    let mut std = cam;
    std.extend(pose);
    merge(
        json!({
            "model": "pinhole",
            "method": "dlt+lm",
            "intrinsics": "estimated by DLT (no distortion)",
            "rotation_xyzw": fit.camera_from_rig.rotation_xyzw,
            "translation_m": fit.camera_from_rig.translation_m,
            "rotation_std_dev_deg": fit.std_dev.rotation_deg,
            "translation_std_dev_m": fit.std_dev.translation_m,
            "fx": fit.camera.fx,
            "fy": fit.camera.fy,
            "cx": fit.camera.cx,
            "cy": fit.camera.cy,
            "skew": fit.skew,
            "projection": fit.projection,
            "std_dev": std,
            "points": fit.quality.errors_px.len(),
        }),
        quality_json(&fit.quality),
    )
}

fn quality_lines(q: &FitQuality) -> String {
    format!(
        "  reprojection error: mean {:.3} px, RMS {:.3} px, max {:.3} px\n  \
         leave-one-out:      mean {:.3} px, RMS {:.3} px, max {:.3} px\n",
        q.residuals.mean, q.residuals.rms, q.residuals.max, q.loo.mean, q.loo.rms, q.loo.max
    )
}

fn paper_summary(fit: &PaperFit, n: usize) -> String {
    let row = |c: &[f64; 4], s: &[f64; 4]| {
        c.iter()
            .zip(s)
            .map(|(c, s)| format!("{c:.2} ± {s:.2}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    format!(
        "paper model (eq. 4-5, per axis, least squares) from {n} pairs\n  \
         cx = [{}]\n  cy = [{}]\n  (paper: cx = [111.2 479.1 254.7 39.0], cy = [175.8 550.4 235.3 19.8]; \
         mm, px, px, mm; ± one std dev)\n{}",
        row(&fit.model.cx, &fit.std_dev_cx),
        row(&fit.model.cy, &fit.std_dev_cy),
        quality_lines(&fit.quality)
    )
}

fn pose_lines(t: &scanrig_core::rig::RigToCamera, rot_sd: [f64; 3], t_sd: [f64; 3]) -> String {
    format!(
        "  rotation_xyzw = [{:.6}, {:.6}, {:.6}, {:.6}]  (± [{:.3}, {:.3}, {:.3}] deg)\n  \
         translation_m = [{:.4}, {:.4}, {:.4}]  (± [{:.4}, {:.4}, {:.4}] m)\n",
        t.rotation_xyzw[0],
        t.rotation_xyzw[1],
        t.rotation_xyzw[2],
        t.rotation_xyzw[3],
        rot_sd[0],
        rot_sd[1],
        rot_sd[2],
        t.translation_m[0],
        t.translation_m[1],
        t.translation_m[2],
        t_sd[0],
        t_sd[1],
        t_sd[2],
    )
}

fn pose_summary(fit: &PoseFit, n: usize) -> String {
    let outliers = fit.outliers();
    format!(
        "T_cam<-rig by PnP (RANSAC + Huber LM, full lens model) from {} of {n} pairs{}\n{}{}",
        n - outliers.len(),
        if outliers.is_empty() {
            String::new()
        } else {
            format!(" (rejected: {outliers:?})")
        },
        pose_lines(
            &fit.camera_from_rig,
            fit.rotation_std_deg,
            fit.translation_std_m
        ),
        quality_lines(&fit.quality)
    )
}

fn projection_summary(fit: &ProjectionFit, n: usize) -> String {
    let s = &fit.std_dev;
    format!(
        "no --intrinsics: full projection by DLT + LM (no lens distortion) from {n} pairs;\n  \
         K is fitted to these pairs, not a camera calibration — pass --intrinsics for the full model\n  \
         fx = {:.1} ± {:.1}, fy = {:.1} ± {:.1}, cx = {:.1} ± {:.1}, cy = {:.1} ± {:.1}, skew = {:.2} ± {:.2} px\n{}{}",
        fit.camera.fx,
        s.fx,
        fit.camera.fy,
        s.fy,
        fit.camera.cx,
        s.cx,
        fit.camera.cy,
        s.cy,
        fit.skew,
        s.skew,
        pose_lines(&fit.camera_from_rig, s.rotation_deg, s.translation_m),
        quality_lines(&fit.quality)
    )
}

/// Draws observed (green circle) and reprojected (red cross) pixels on the --image.
fn write_overlay(
    args: &ExtrinsicsArgs,
    dir: &Path,
    drawn: &[([f64; 2], Option<[f64; 2]>)],
) -> anyhow::Result<()> {
    let Some(image_path) = &args.image else {
        bail!("--overlay needs --image (the camera frame the pixels were picked in)");
    };
    let mut img = image::open(image_path)
        .with_context(|| format!("reading {}", image_path.display()))?
        .to_rgb8();
    let (w, h) = img.dimensions();
    let mut put = |x: i64, y: i64, c: [u8; 3]| {
        if (0..i64::from(w)).contains(&x) && (0..i64::from(h)).contains(&y) {
            img.put_pixel(x as u32, y as u32, image::Rgb(c));
        }
    };
    for (observed, predicted) in drawn {
        let (ox, oy) = (observed[0].round() as i64, observed[1].round() as i64);
        for k in 0..32 {
            let a = f64::from(k) * std::f64::consts::TAU / 32.0;
            put(
                ox + (5.0 * a.cos()).round() as i64,
                oy + (5.0 * a.sin()).round() as i64,
                [0, 255, 0],
            );
        }
        if let Some(p) = predicted {
            let (px, py) = (p[0].round() as i64, p[1].round() as i64);
            for d in -4..=4 {
                put(px + d, py, [255, 0, 0]);
                put(px, py + d, [255, 0, 0]);
            }
        }
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let out = dir.join("extrinsics_overlay.png");
    img.save(&out)
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(())
}
