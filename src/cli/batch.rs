//! `scanrig batch process|plan`: finds the recordings of the sources, plans them
//! ([`scanrig_batch::plan()`]) and runs the plan here ([`scanrig_batch::run()`]) or prints
//! it for another scheduler.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;

use clap::{Args, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use scanrig::jobs::process::ProcessOptions;
use scanrig_batch::source::{Source, discover};
use scanrig_batch::{BatchProgress, BatchReport, Plan, RecordingResult, Status};

use super::EXIT_DATA_LOST;
use super::args::SourceArgs;
use super::dataset::EndpointArgs;

#[derive(Debug, Subcommand)]
pub enum BatchCommand {
    /// Process every recording of the sources into OUT_ROOT/<recording>/<calibration>/;
    /// finished results are skipped, a re-run after a crash does the rest (exit 3 when a
    /// recording failed).
    Process(ProcessBatchArgs),
    /// The same work as independent tasks (each with its `scanrig process` invocation) for
    /// any scheduler; finished results are left out.
    Plan(PlanArgs),
}

/// What both subcommands take: the sources, calibration, output root and `process`'s
/// settings.
#[derive(Debug, Args)]
pub struct BatchArgs {
    /// Folders, datasets (folder or dataset.json), catalogue files (scanrig catalog --json)
    /// or s3://BUCKET/PREFIX URLs.
    #[arg(required = true, value_name = "SOURCE")]
    pub sources: Vec<String>,
    /// Calibration file (TOML) every recording is processed with.
    #[arg(short, long)]
    pub calibration: PathBuf,
    /// Results go to OUT_ROOT/<recording>/<first 12 hex of the calibration's SHA-256>/;
    /// a folder or an s3://BUCKET/PREFIX URL.
    #[arg(short, long, value_name = "OUT_ROOT")]
    pub output: PathBuf,
    #[command(flatten)]
    pub endpoint: EndpointArgs,
    /// Only sweeps starting at least this many seconds after the first scan.
    #[arg(long, value_name = "SECONDS")]
    pub start: Option<f64>,
    /// Only sweeps starting less than this many seconds after the first scan.
    #[arg(long, value_name = "SECONDS")]
    pub end: Option<f64>,
    #[command(flatten)]
    pub laser_tilt: SourceArgs,
    /// Colour from this image topic (as `scanrig process --camera`).
    #[arg(long, value_name = "TOPIC")]
    pub camera: Option<String>,
    /// Also write pcd/ in every result.
    #[arg(long)]
    pub pcd: bool,
    /// Also write depth/ in every result.
    #[arg(long)]
    pub depth_png: bool,
}

#[derive(Debug, Args)]
pub struct ProcessBatchArgs {
    #[command(flatten)]
    pub batch: BatchArgs,
    /// Recordings processed at once (default: half the cores; each one's sweeps use them all).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub jobs: Option<u32>,
    /// Print the summary (batch.json's content) as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct PlanArgs {
    #[command(flatten)]
    pub batch: BatchArgs,
    /// Print the plan as JSON (else one shell command line per task).
    #[arg(long)]
    pub json: bool,
}

pub fn run(command: BatchCommand) -> anyhow::Result<ExitCode> {
    match command {
        BatchCommand::Process(args) => process(&args),
        BatchCommand::Plan(args) => plan(&args),
    }
}

impl BatchArgs {
    /// `process`'s settings for every recording.
    fn template(&self) -> ProcessOptions {
        let mut options = ProcessOptions::new(Vec::new(), self.calibration.clone(), PathBuf::new());
        options.start_s = self.start;
        options.end_s = self.end;
        options.pcd = self.pcd;
        options.depth_png = self.depth_png;
        options.camera_topic = self.camera.clone();
        self.laser_tilt.apply(&mut options.sweep);
        options
    }

    fn plan(&self, template: &ProcessOptions) -> anyhow::Result<Plan> {
        let sources = self
            .sources
            .iter()
            .map(|s| Source::parse(s))
            .collect::<Result<Vec<_>, _>>()?;
        let store = self.endpoint.options();
        let recordings = discover(&sources, &store)?;
        // Inputs and finished results' provenance are read from object storage alike.
        let read: Vec<PathBuf> = recordings
            .iter()
            .flat_map(|r| &r.parts)
            .map(|p| PathBuf::from(&p.location))
            .chain([self.output.clone()])
            .collect();
        super::remote::open_urls(&read, &self.endpoint)?;
        Ok(scanrig_batch::plan(
            &recordings,
            &self.calibration,
            &self.output,
            template,
            &store,
        )?)
    }
}

fn plan(args: &PlanArgs) -> anyhow::Result<ExitCode> {
    let plan = args.batch.plan(&args.batch.template())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&plan)?);
    } else {
        print!("{}", shell_lines(&plan));
    }
    Ok(ExitCode::SUCCESS)
}

fn process(args: &ProcessBatchArgs) -> anyhow::Result<ExitCode> {
    let template = args.batch.template();
    let plan = args.batch.plan(&template)?;
    let jobs = args
        .jobs
        .map_or_else(scanrig_batch::default_jobs, |j| j as usize);
    let progress = BarProgress::new(!args.json);
    let store = args.batch.endpoint.options();
    let report = scanrig_batch::run(&plan, &template, &store, jobs, &progress);
    let written = report.write(&store)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", table(&report));
        println!("summary: {}", written.display());
    }
    Ok(if report.failed > 0 {
        ExitCode::from(EXIT_DATA_LOST)
    } else {
        ExitCode::SUCCESS
    })
}

/// The plan as a shell script: the protocol of each task on one line (a task into object
/// storage is its command alone), skipped and failed recordings as comments.
fn shell_lines(plan: &Plan) -> String {
    let mut out = String::new();
    for s in &plan.skipped {
        out += &format!("# {}: skipped: {}\n", s.recording, s.reason);
    }
    for s in &plan.failed {
        out += &format!("# {}: failed: {}\n", s.recording, s.reason);
    }
    for task in &plan.tasks {
        let command: Vec<String> = task.command.iter().map(|a| quote(a)).collect();
        let command = command.join(" ");
        out += &match &task.partial {
            Some(partial) => format!(
                "rm -rf {partial} && {command} >/dev/null && mv {partial} {}\n",
                quote(&task.output.display().to_string()),
                partial = quote(&partial.display().to_string()),
            ),
            None => format!("{command} >/dev/null\n"),
        };
    }
    out
}

/// `text` as one shell word.
fn quote(text: &str) -> String {
    let plain = !text.is_empty()
        && text
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"/._-+:=,@".contains(&b));
    if plain {
        text.to_owned()
    } else {
        format!("'{}'", text.replace('\'', r"'\''"))
    }
}

/// The summary table: one row per recording, then the totals.
fn table(report: &BatchReport) -> String {
    let mut out = format!(
        "{:<32} {:<8} {:>6} {:>10} {:>9} {:>8}  {}\n",
        "recording", "status", "sweeps", "points", "coloured", "time", "result / reason"
    );
    let or_dash = |v: Option<String>| v.unwrap_or_else(|| "-".into());
    for r in &report.recordings {
        let detail = match r.status {
            Status::Done => r.output.as_ref().map(|o| o.display().to_string()),
            _ => r.reason.clone(),
        };
        out += &format!(
            "{:<32} {:<8} {:>6} {:>10} {:>9} {:>8}  {}\n",
            r.recording,
            status_name(r.status),
            or_dash(r.sweeps.map(|s| s.to_string())),
            or_dash(r.points.map(|p| p.to_string())),
            or_dash(r.coloured_fraction.map(|f| format!("{:.1} %", 100.0 * f))),
            or_dash(r.elapsed_s.map(|s| format!("{s:.1} s"))),
            detail.unwrap_or_default()
        );
    }
    out += &format!(
        "{} done, {} skipped, {} failed; {} points in {:.1} s\n",
        report.done, report.skipped, report.failed, report.points, report.elapsed_s
    );
    out
}

fn status_name(status: Status) -> &'static str {
    match status {
        Status::Done => "done",
        Status::Skipped => "skipped",
        Status::Failed => "failed",
    }
}

/// The batch's one bar on a terminal (indicatif hides it elsewhere): sweeps written of the
/// sweeps expected (each recording's summary count, corrected when it starts), recordings
/// finished in its message; a line per failed recording.
struct BarProgress {
    bar: Option<ProgressBar>,
    recordings: Mutex<(u64, u64)>,
}

const BAR: &str = "{spinner} batch [{bar:30}] {msg}, {pos}/{len} sweeps, {per_sec}, {eta} left";

impl BarProgress {
    fn new(draw: bool) -> Self {
        BarProgress {
            bar: draw.then(|| {
                let bar = ProgressBar::new(0);
                if let Ok(style) = ProgressStyle::with_template(BAR) {
                    bar.set_style(style.progress_chars("=> "));
                }
                bar
            }),
            recordings: Mutex::new((0, 0)),
        }
    }

    fn show_recordings(&self) {
        let (done, total) = *self
            .recordings
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if let Some(bar) = &self.bar {
            bar.set_message(format!("{done}/{total} recordings"));
        }
    }
}

impl BatchProgress for BarProgress {
    fn begin(&self, recordings: u64, expected_sweeps: u64) {
        self.recordings
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .1 = recordings;
        if let Some(bar) = &self.bar {
            bar.set_length(expected_sweeps);
        }
        self.show_recordings();
    }

    fn sweeps_found(&self, expected: u64, sweeps: u64) {
        if let Some(bar) = &self.bar {
            let length = bar.length().unwrap_or(0);
            bar.set_length((length + sweeps).saturating_sub(expected));
        }
    }

    fn sweeps_done(&self, sweeps: u64) {
        if let Some(bar) = &self.bar {
            bar.inc(sweeps);
        }
    }

    fn finished(&self, result: &RecordingResult) {
        self.recordings
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .0 += 1;
        self.show_recordings();
        if result.status == Status::Failed {
            let line = format!(
                "{}: failed: {}",
                result.recording,
                result.reason.as_deref().unwrap_or("")
            );
            match &self.bar {
                Some(bar) => bar.println(line),
                None => eprintln!("{line}"),
            }
        }
    }

    fn end(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
