//! `scanrig dataset create|verify|push|pull`: runs [`scanrig_dataset`]'s operations and prints
//! their reports.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Subcommand};

use scanrig_dataset::verify::VerifyReport;
use scanrig_dataset::{CreateOptions, Location, StoreOptions};

use super::EXIT_DATA_LOST;

#[derive(Debug, Subcommand)]
pub enum DatasetCommand {
    /// Lay out a dataset folder: raw, calibration and processed files (hard-linked or copied,
    /// never moved), dataset.json, a README.md card and preview pictures.
    Create(CreateArgs),
    /// Re-hash every file and walk every MCAP file (exit 0 intact, 3 missing, changed,
    /// damaged or unexpected files).
    Verify(VerifyArgs),
    /// Copy a dataset folder to s3://BUCKET/PREFIX or a folder; a re-run resumes.
    Push(PushArgs),
    /// Copy a dataset from s3://BUCKET/PREFIX or a folder, checking every file's SHA-256.
    Pull(PullArgs),
}

#[derive(Debug, Args)]
pub struct CreateArgs {
    /// The new dataset folder (must not exist, or be empty).
    pub dir: PathBuf,
    /// A raw recording (repeatable).
    #[arg(long = "recording", value_name = "RAW", required = true)]
    pub recordings: Vec<PathBuf>,
    /// A calibration file (repeatable).
    #[arg(long = "calibration", value_name = "CALIB")]
    pub calibrations: Vec<PathBuf>,
    /// An output folder of `scanrig process` (repeatable); the raw files and calibration
    /// its provenance names must be among the inputs.
    #[arg(long = "processed", value_name = "OUT_DIR")]
    pub processed: Vec<PathBuf>,
    /// Default: the folder's name.
    #[arg(long)]
    pub title: Option<String>,
    /// Who made the dataset, for its card and manifest.
    #[arg(long)]
    pub author: Option<String>,
    /// An SPDX licence expression (e.g. CC-BY-4.0).
    #[arg(long, value_name = "SPDX")]
    pub license: Option<String>,
    /// A paragraph on what was recorded, where and why, for the card.
    #[arg(long, value_name = "TEXT")]
    pub description: Option<String>,
    /// Print the manifest as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct VerifyArgs {
    /// The dataset folder (holding dataset.json).
    pub dir: PathBuf,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Where the S3 server is.
#[derive(Debug, Args)]
pub struct EndpointArgs {
    /// An S3-compatible server (e.g. http://127.0.0.1:8333); default AWS_ENDPOINT_URL, else AWS.
    #[arg(long, value_name = "URL")]
    pub endpoint: Option<String>,
}

#[derive(Debug, Args)]
pub struct PushArgs {
    /// The dataset folder to upload (holding dataset.json).
    pub dir: PathBuf,
    /// s3://BUCKET/PREFIX or a folder.
    pub url: String,
    #[command(flatten)]
    pub endpoint: EndpointArgs,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct PullArgs {
    /// s3://BUCKET/PREFIX or a folder.
    pub url: String,
    /// The folder to copy it into.
    pub dir: PathBuf,
    #[command(flatten)]
    pub endpoint: EndpointArgs,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

impl EndpointArgs {
    pub fn options(&self) -> StoreOptions {
        StoreOptions {
            endpoint: self.endpoint.clone(),
        }
    }
}

pub fn run(command: DatasetCommand) -> anyhow::Result<ExitCode> {
    match command {
        DatasetCommand::Create(args) => create(args),
        DatasetCommand::Verify(args) => verify(&args),
        DatasetCommand::Push(args) => push(&args),
        DatasetCommand::Pull(args) => pull(&args),
    }
}

fn create(args: CreateArgs) -> anyhow::Result<ExitCode> {
    let options = CreateOptions {
        dir: args.dir,
        recordings: args.recordings,
        calibrations: args.calibrations,
        processed: args.processed,
        title: args.title,
        author: args.author,
        license: args.license,
        description: args.description,
    };
    let manifest = scanrig_dataset::create(&options)?;
    if args.json {
        println!(
            "{}",
            String::from_utf8_lossy(&manifest.to_json()).trim_end()
        );
    } else {
        println!(
            "{}: dataset {:?}: {} files ({:.1} MB): {} recordings, {} calibrations, {} processed results",
            options.dir.display(),
            manifest.title,
            manifest.files.len(),
            manifest.bytes() as f64 / 1e6,
            manifest.recordings.len(),
            manifest.calibrations.len(),
            manifest.processed.len()
        );
        println!(
            "  card: {}  manifest: {}",
            options.dir.join(scanrig_dataset::CARD).display(),
            options.dir.join(scanrig_dataset::MANIFEST).display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn verify(args: &VerifyArgs) -> anyhow::Result<ExitCode> {
    let report = scanrig_dataset::verify(&args.dir)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", verify_summary(&report));
    }
    Ok(if report.intact {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(EXIT_DATA_LOST)
    })
}

/// The human report of `verify`: one line of totals, then one per problem.
fn verify_summary(report: &VerifyReport) -> String {
    let mut out = format!(
        "{}: {} — {} files, {:.1} MB hashed in {:.2} s ({:.0} MB/s)\n",
        report.dir.display(),
        if report.intact {
            "intact"
        } else {
            "NOT intact"
        },
        report.files,
        report.bytes as f64 / 1e6,
        report.elapsed_s,
        report.bytes as f64 / 1e6 / report.elapsed_s.max(1e-9)
    );
    for path in &report.missing {
        out += &format!("  missing: {path}\n");
    }
    for c in &report.changed {
        out += &format!(
            "  changed: {} ({} bytes, SHA-256 {}; the manifest says {} bytes, {})\n",
            c.path, c.found_bytes, c.found_sha256, c.bytes, c.sha256
        );
    }
    for d in &report.damaged {
        for damage in &d.damage {
            out += &format!("  damaged: {}: {damage}\n", d.path);
        }
    }
    for path in &report.unexpected {
        out += &format!("  unexpected: {path}\n");
    }
    out
}

fn push(args: &PushArgs) -> anyhow::Result<ExitCode> {
    let target = Location::parse(&args.url)?;
    let report = scanrig_dataset::push(&args.dir, &target, &args.endpoint.options())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "{} → {}: {} files uploaded ({:.1} MB), {} already there, in {:.2} s ({:.0} MB/s)",
            report.dir.display(),
            report.target,
            report.uploaded.len(),
            report.bytes_uploaded as f64 / 1e6,
            report.skipped.len(),
            report.elapsed_s,
            report.bytes_uploaded as f64 / 1e6 / report.elapsed_s.max(1e-9)
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn pull(args: &PullArgs) -> anyhow::Result<ExitCode> {
    let source = Location::parse(&args.url)?;
    let report = scanrig_dataset::pull(&source, &args.dir, &args.endpoint.options())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "{} → {}: {} files downloaded ({:.1} MB), {} already in place, in {:.2} s ({:.0} MB/s)",
            report.source,
            report.dir.display(),
            report.downloaded.len(),
            report.bytes_downloaded as f64 / 1e6,
            report.skipped.len(),
            report.elapsed_s,
            report.bytes_downloaded as f64 / 1e6 / report.elapsed_s.max(1e-9)
        );
        for c in &report.changed {
            println!(
                "  changed on the server, not written: {} ({} bytes, SHA-256 {}; the manifest says {} bytes, {})",
                c.path, c.found_bytes, c.found_sha256, c.bytes, c.sha256
            );
        }
    }
    if !report.complete {
        eprintln!(
            "error: {} object(s) do not match the manifest; {} was not written",
            report.changed.len(),
            scanrig_dataset::MANIFEST
        );
        return Ok(ExitCode::from(EXIT_DATA_LOST));
    }
    Ok(ExitCode::SUCCESS)
}
