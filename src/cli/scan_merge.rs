//! `vestim scan-merge`: combine the shard results of a scan into the table of an unsharded run.

use crate::cli::output::{note, outln};
use anyhow::{bail, Context, Result};
use std::path::PathBuf;
use vestim::experiments::scan::{self, store};

/// Arguments of `vestim scan-merge`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Folder with the shard results (`scan.shard-I-of-N.csv` and `.json`), or results files.
    #[arg(required = true, value_name = "DIR|FILE.csv")]
    pub inputs: Vec<PathBuf>,
    /// Where to write the merged `scan.csv`, `scan.json`, summary and plots (default: the
    /// folder of the first input).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write the merged table even when some jobs have no result yet (they are listed).
    #[arg(long)]
    pub partial: bool,
    /// Size rule: the smallest H whose median validation error is within this fraction of the
    /// best median.
    #[arg(long, default_value_t = 0.05, value_name = "FRACTION", allow_hyphen_values = true, value_parser = crate::cli::values::tolerance)]
    pub tolerance: f64,
}

pub fn run(args: &Args) -> Result<()> {
    let mut files = Vec::new();
    for input in &args.inputs {
        if input.is_dir() {
            let found = store::find_shards(input)?;
            if found.is_empty() {
                bail!(
                    "{} holds no shard results (scan.shard-I-of-N.csv); run `vestim scan --shard I/N --out {}` first",
                    input.display(),
                    input.display()
                );
            }
            files.extend(found);
        } else {
            if !input.exists() {
                bail!(
                    "{} does not exist; give the folder of a sharded scan or its scan.shard-I-of-N.csv files",
                    input.display()
                );
            }
            let json = input.with_extension("json");
            if !json.exists() {
                bail!(
                    "{} has no {} beside it: a scan's results are a .csv and a .json of the same name (`vestim scan --out DIR` writes both)",
                    input.display(),
                    json.display()
                );
            }
            files.push(input.clone());
        }
    }
    let out = match &args.out {
        Some(d) => d.clone(),
        None => {
            let first = &args.inputs[0];
            if first.is_dir() {
                first.clone()
            } else {
                first.parent().map(PathBuf::from).unwrap_or_default()
            }
        }
    };
    let parts = store::read_parts(&files)?;
    let (config, table) = scan::merge(&parts)?;
    let missing = table.missing();
    note!(
        "merged {} files: {} of {} jobs",
        parts.len(),
        table.len(),
        config.plan.len()
    );
    if !missing.is_empty() {
        let list: Vec<String> = missing.iter().take(5).map(|k| k.to_string()).collect();
        let more = missing.len().saturating_sub(5);
        let msg = format!(
            "{} jobs have no result yet ({}{}); resume the shards that hold them (same command, same --out)",
            missing.len(),
            list.join("; "),
            if more > 0 { format!("; and {more} more") } else { String::new() }
        );
        if !args.partial {
            bail!("{msg}, or pass --partial");
        }
        note!("warning: {msg}");
    }
    let files = store::ScanFiles::new(&out, config.shard);
    table.write_csv(&files.csv)?;
    config.write(&files.json)?;
    let (summaries, written) = store::write_outputs(&out, &config, &table, args.tolerance)
        .context("writing the scan summary and plots")?;
    super::scan::record_outputs(&out, &files, &written)?;
    for line in scan::summary::summary_lines(&summaries) {
        outln!("{line}");
    }
    outln!("{}", files.csv.display());
    for p in written {
        outln!("{}", p.display());
    }
    Ok(())
}
