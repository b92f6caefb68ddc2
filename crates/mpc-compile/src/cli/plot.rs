//! `mpc-compile plot`: picture of a table's first-stage partition in ẑ space (PNG or SVG by
//! extension), coloured by law, value function or one input component. See docs/plots.md.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use mpc_compile::plot::trajectory::read_trajectory;
use mpc_compile::plot::{render, scene, Colouring, Format, PlotOptions, Slice};
use mpc_compile::table::read_back;

use super::inspect::{parse_table, read_table_bytes};

/// Arguments of `plot`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Slices: --slice I,J[:V,...] shows ẑI (horizontal) against ẑJ (vertical), 1-based, with the \
other coordinates fixed to the values V in increasing index order (all zero when omitted). \
Heat maps (--value, --law) sample the first containing region at the centre of each grid cell. \
Trajectory files: CSV with one state z1,...,z_nz per line (optional header), or JSON \
[[z1, ...], ...] / {\"states\": [...]} for a .json name.")]
pub struct Args {
    /// Table written by `mpc-compile build`.
    table: PathBuf,
    /// Output image, .png or .svg (written atomically).
    #[arg(short, long, value_name = "FILE.png|FILE.svg")]
    output: PathBuf,
    /// Plane to draw for nz > 2 (default 1,2 with the other coordinates 0).
    #[arg(long, value_name = "I,J:V,...")]
    slice: Option<String>,
    /// Colour by the stored value function (grid-sampled heat map).
    #[arg(long, conflicts_with = "law")]
    value: bool,
    /// Colour by input component K (1-based) of the law at --theta (grid-sampled heat map).
    #[arg(long, value_name = "K")]
    law: Option<usize>,
    /// Scheduling parameter for --law, comma-separated (default: the simplex barycentre).
    #[arg(long, value_name = "T1,T2,...", requires = "law")]
    theta: Option<String>,
    /// Heat-map cells per axis.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..=2000))]
    grid: u32,
    /// Overlay this closed-loop trajectory (CSV or JSON, see below).
    #[arg(long, value_name = "FILE")]
    trajectory: Option<PathBuf>,
}

fn parse_theta(text: &str) -> anyhow::Result<Vec<f64>> {
    text.split(',')
        .map(|s| {
            s.trim()
                .parse::<f64>()
                .with_context(|| format!("--theta {text:?}: {s:?} is not a number"))
        })
        .collect()
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let format = Format::from_path(&args.output)?;
    let bytes = read_table_bytes(&args.table)?;
    parse_table(&args.table, &bytes)?;
    let c = read_back(&bytes).with_context(|| format!("decoding '{}'", args.table.display()))?;
    let slice = match &args.slice {
        Some(text) => Slice::parse(text, c.nz)?,
        None => Slice::default_for(c.nz)?,
    };
    let colouring = match (args.value, args.law) {
        (true, _) => Colouring::Value,
        (false, Some(0)) => bail!("--law counts input components from 1"),
        (false, Some(k)) => Colouring::Input {
            k: k - 1,
            theta: match &args.theta {
                Some(t) => parse_theta(t)?,
                None => vec![1.0 / c.ntheta as f64; c.ntheta],
            },
        },
        (false, None) => Colouring::Law,
    };
    let trajectory = match &args.trajectory {
        Some(p) => Some(read_trajectory(p, c.nz)?),
        None => None,
    };
    let name = args
        .table
        .file_stem()
        .map_or_else(|| "table".into(), |s| s.to_string_lossy().into_owned());
    let opts = PlotOptions {
        name,
        slice,
        colouring,
        grid: args.grid as usize,
        trajectory,
    };
    let sc = scene(&c, &opts)?;
    let image = render(&sc, format)?;
    super::inspect::write_output(&image, &args.output)?;
    let cut = if sc.unbounded > 0 {
        format!(", {} unbounded (cut at the view box)", sc.unbounded)
    } else {
        String::new()
    };
    eprintln!(
        "{} of {} regions drawn{cut} -> {}",
        sc.polygons.len(),
        c.regions.len(),
        args.output.display()
    );
    Ok(ExitCode::SUCCESS)
}
