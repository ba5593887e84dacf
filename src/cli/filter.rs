//! `scanrig filter`: runs [`scanrig::jobs::filter`] and prints its report.

use std::process::ExitCode;

use scanrig::jobs::filter::{FilterOptions, filter};
use scanrig_log::ChunkCompression;

use super::args::{Compression, FilterArgs};
use super::progress::StderrProgress;

/// The bar `filter` draws on a terminal while it copies messages.
const BAR: &str = "{spinner} filtering [{bar:30}] {bytes}/{total_bytes}, {bytes_per_sec}";

pub fn run(args: &FilterArgs) -> anyhow::Result<ExitCode> {
    super::remote::open_urls(&args.inputs, &args.endpoint)?;
    let options = FilterOptions {
        inputs: args.inputs.clone(),
        output: args.output.clone(),
        start_s: args.start,
        end_s: args.end,
        topics: args.topic.clone(),
        exclude_topics: args.exclude_topic.clone(),
        no_camera: args.no_camera,
        compression: match args.compression {
            Compression::Zstd => ChunkCompression::Zstd(3),
            Compression::Lz4 => ChunkCompression::Lz4,
            Compression::None => ChunkCompression::None,
        },
    };
    let progress = if args.json {
        StderrProgress::lines()
    } else {
        StderrProgress::with_bar(BAR)
    };
    let report = filter(&options, &progress)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "{}: {} messages on {} topics from {} input(s), {} metadata records, {} attachments, {:.1} MB",
        report.output.display(),
        report.messages,
        report.topics.len(),
        report.inputs.len(),
        report.metadata_records,
        report.attachments,
        report.output_bytes as f64 / 1e6
    );
    for (topic, count) in &report.topics {
        println!("  {topic}: {count}");
    }
    Ok(ExitCode::SUCCESS)
}
