//! `mpc-compile plot`: picture of a table's first-stage partition in ẑ space (PNG or SVG by
//! extension), coloured by law, value function or one input component. See docs/plots.md.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use mpc_compile::plot::trajectory::read_trajectory;
use mpc_compile::plot::{render, scene, Colouring, Format, PlotOptions, Slice};
use mpc_compile::table::{read_back_scheduled, read_left_inverses};

use super::files::Paths;
use mpc_compile::table::{parse_table, read_table_bytes};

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
    /// Scheduling parameter for --law, comma-separated (default: the barycentre of the
    /// simplex, or of the plotted piece). With scheduling pieces it must lie in the piece.
    #[arg(long, value_name = "T1,T2,...", requires = "law")]
    theta: Option<String>,
    /// Scheduling piece whose partition is drawn (0-based; tables with pieces, see inspect).
    #[arg(long, value_name = "I", default_value_t = 0)]
    piece: usize,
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

/// λ = L θ when θ (nθ entries, on the simplex) lies in the piece within `tol`, clamped at 0
/// and renormalised (the runtime's rule); `None` otherwise.
fn lambda_in_piece(
    theta: &[f64],
    vertices: &[Vec<f64>],
    left: &[Vec<f64>],
    tol: f64,
) -> Option<Vec<f64>> {
    if theta.len() != vertices.first()?.len() {
        return None;
    }
    let lambda: Vec<f64> = left
        .iter()
        .map(|row| row.iter().zip(theta).map(|(a, b)| a * b).sum())
        .collect();
    let residual = (0..theta.len())
        .map(|i| {
            let back: f64 = vertices.iter().zip(&lambda).map(|(v, l)| l * v[i]).sum();
            (back - theta[i]).abs()
        })
        .fold(0.0f64, f64::max);
    if lambda.iter().any(|l| *l < -tol) || residual.is_nan() || residual > tol {
        return None;
    }
    let clamped: Vec<f64> = lambda.iter().map(|l| l.max(0.0)).collect();
    let sum: f64 = clamped.iter().sum();
    Some(clamped.iter().map(|l| l / sum).collect())
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let format = Format::from_path(&args.output)?;
    let mut paths = Paths::new().input("TABLE", &args.table);
    if let Some(t) = &args.trajectory {
        paths = paths.input("--trajectory", t);
    }
    paths.output("-o", &args.output).check()?;
    let bytes = read_table_bytes(&args.table)?;
    parse_table(&args.table, &bytes)?;
    let decode = |e| anyhow::Error::new(e).context(format!("decoding '{}'", args.table.display()));
    let mut s = read_back_scheduled(&bytes).map_err(decode)?;
    let pieces = s.pieces.len();
    if args.piece >= pieces {
        bail!(
            "--piece {}: the table has {pieces} scheduling piece{} (give 0..={})",
            args.piece,
            if pieces == 1 { "" } else { "s" },
            pieces - 1
        );
    }
    let left = read_left_inverses(&bytes).map_err(decode)?;
    let tol = s.scheduling_tolerance;
    let piece = s.pieces.swap_remove(args.piece);
    let c = piece.controller;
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
                Some(t) if pieces > 1 => {
                    lambda_in_piece(&parse_theta(t)?, &piece.vertices, &left[args.piece], tol)
                        .ok_or_else(|| {
                            anyhow::anyhow!(
                                "--theta {t} is not in piece {} (vertices {:?}): give θ in the plotted piece",
                                args.piece,
                                piece.vertices
                            )
                        })?
                }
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
        piece: (pieces > 1).then_some((args.piece, pieces)),
    };
    let sc = scene(&c, &opts)?;
    let image = render(&sc, format)?;
    super::files::write_output(&image, &args.output)?;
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
