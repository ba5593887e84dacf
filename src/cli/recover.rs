//! `scanrig recover`: runs [`scanrig_log::recover`] and maps its report to the exit status.

use std::process::ExitCode;

use super::EXIT_DATA_LOST;
use super::args::RecoverArgs;
use scanrig_log as log;

pub fn run(args: &RecoverArgs) -> anyhow::Result<ExitCode> {
    let report = log::recover(&args.input, &args.output)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "{} → {}: {} messages on {} channels, {} metadata records, {} attachments",
            args.input.display(),
            args.output.display(),
            report.messages,
            report.channels,
            report.metadata,
            report.attachments
        );
        for damage in &report.damage {
            println!("  lost: {damage}");
        }
        for damage in &report.summary_damage {
            println!("  summary damaged, rebuilt from the data: {damage}");
        }
        if report.orphan_messages > 0 {
            println!(
                "  lost: {} messages whose channel was not declared",
                report.orphan_messages
            );
        }
        if !report.data_end_seen && report.damage.is_empty() {
            println!("  the data section ends without its end record: anything after it was lost");
        }
    }
    if !report.salvaged_anything() {
        // An empty output would only look like a recording.
        let _ = std::fs::remove_file(&args.output);
        eprintln!("error: nothing readable in {}", args.input.display());
        return Ok(ExitCode::FAILURE);
    }
    Ok(if report.lost_anything() {
        ExitCode::from(EXIT_DATA_LOST)
    } else {
        ExitCode::SUCCESS
    })
}
