//! `tandem plot`: figures (PNG and SVG) of a recorded run, or of a parameter study.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use tandem::study::Study;
use tandem_plot::extract;
use tandem_recording::Recording;

use super::InputError;

#[derive(clap::Args)]
#[command(group = clap::ArgGroup::new("what").required(true).args(["input", "gain_study"]))]
pub struct Args {
    /// A run directory of `tandem launch` (run.mcap and its segments) or an MCAP file.
    #[arg(value_name = "RUN_DIR|FILE.mcap")]
    pub input: Option<PathBuf>,
    /// Where to write the figures [default: <run dir>/plots, or <file>-plots next to a file;
    /// for a study, <config>-study].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// The mission config, for recordings that do not carry theirs.
    #[arg(long, value_name = "CONFIG")]
    pub config: Option<PathBuf>,
    /// Override a config value (repeatable), as for `tandem sim`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Run the mission CONFIG once per value of --param and compare the runs in one figure.
    #[arg(long, value_name = "CONFIG", conflicts_with_all = ["input", "config"], requires_all = ["param", "values"])]
    pub gain_study: Option<PathBuf>,
    /// The config key studied: `tasks.alignment.gain`.
    #[arg(long, value_name = "KEY")]
    pub param: Option<String>,
    /// The values of the key, comma separated: `0.01,0.2,0.8`.
    #[arg(long, value_name = "V1,V2,...", value_delimiter = ',')]
    pub values: Vec<String>,
    /// The task whose error the study compares [default: the task of --param].
    #[arg(long, value_name = "TASK")]
    pub metric: Option<String>,
}

pub fn run(args: Args) -> Result<ExitCode> {
    let started = std::time::Instant::now();
    let (out, files) = match (&args.input, &args.gain_study) {
        (_, Some(config)) => {
            let figure = tandem::study::run(&Study {
                config,
                overrides: &args.overrides,
                param: args.param.as_deref().unwrap_or_default(),
                values: &args.values,
                metric: args.metric.as_deref(),
            })
            .map_err(|e| InputError(format!("{e:#}")))?;
            let out = args.out.clone().unwrap_or_else(|| {
                let stem = config
                    .file_stem()
                    .map_or("mission".into(), |s| s.to_string_lossy());
                PathBuf::from(format!("{stem}-study"))
            });
            let files = tandem_plot::write_all(&[figure], &out)?;
            (out, files)
        }
        (Some(input), None) => {
            let rec = Recording::read(input).map_err(|e| InputError(format!("{e:#}")))?;
            let mission = rec
                .mission(input, args.config.as_deref(), &args.overrides)
                .map_err(|e| InputError(format!("{e:#}")))?;
            for f in &rec.truncated {
                eprintln!(
                    "warning: {} ends early (a killed logger's segment): plotted up to the cut",
                    f.display()
                );
            }
            let figures = extract::figures(&mission, &rec);
            let out = args
                .out
                .clone()
                .unwrap_or_else(|| tandem_plot::default_out_dir(input));
            let files = tandem_plot::write_all(&figures, &out)?;
            (out, files)
        }
        (None, None) => unreachable!("clap requires an input or --gain-study"),
    };
    eprintln!(
        "wrote {} files to {} in {:.2} s",
        files.len(),
        out.display(),
        started.elapsed().as_secs_f64()
    );
    for f in &files {
        super::print_stdout(&f.display().to_string())?;
    }
    Ok(ExitCode::SUCCESS)
}
