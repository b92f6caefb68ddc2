//! `mpc-compile plot`: picture of a table's first-stage partition in ẑ space, or in z at a
//! fixed θ (PNG or SVG by extension), coloured by law, value function or one input component;
//! every scheduling piece in a grid of panels, or one. See docs/plots.md.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context};
use mpc_compile::plot::space::{in_z_space, zhat_map};
use mpc_compile::plot::trajectory::read_trajectory;
use mpc_compile::plot::{render, render_grid, scene, Colouring, Format, PlotOptions, Slice, Space};
use mpc_compile::table::read_back_scheduled;
use mpc_runtime::Table;

use super::files::Paths;
use mpc_compile::table::{parse_table, read_table_bytes};

/// Arguments of `plot`.
#[derive(Debug, clap::Args)]
#[command(after_help = "\
Slices: --slice I,J[:V,...] shows ẑI (horizontal) against ẑJ (vertical), 1-based, with the \
other coordinates fixed to the values V in increasing index order (all zero when omitted). \
Heat maps (--value, --law) sample the first containing region at the centre of each grid cell. \
Pieces: a table with scheduling pieces is drawn as a grid of panels, one partition per piece \
(--piece I draws piece I alone). --space z --theta T1,... draws the partition over the state z \
at that θ (z is in a region when A(θ) z + f(θ) is; with pieces, the piece θ selects). \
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
    /// Scheduling parameter, comma-separated: of --law (default: the barycentre of the
    /// simplex, or of the plotted piece; with scheduling pieces it must select that piece), and
    /// of the ẑ map for --space z (required there).
    #[arg(long, value_name = "T1,T2,...")]
    theta: Option<String>,
    /// Scheduling piece whose partition is drawn (0-based; tables with pieces, see inspect),
    /// or `all` (the default): one panel per piece.
    #[arg(long, value_name = "I|all")]
    piece: Option<String>,
    /// Axes: `zhat` (the stored regions in ẑ) or `z` (the partition over the state z at
    /// --theta, through ẑ = A(θ) z + f(θ)).
    #[arg(long, value_enum, default_value_t = SpaceArg::Zhat)]
    space: SpaceArg,
    /// Heat-map cells per axis.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..=mpc_compile::plot::MAX_GRID as i64))]
    grid: u32,
    /// Overlay this closed-loop trajectory (CSV or JSON, see below).
    #[arg(long, value_name = "FILE")]
    trajectory: Option<PathBuf>,
}

/// `--space`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum SpaceArg {
    /// ẑ, where the regions are stored.
    Zhat,
    /// The state z at a fixed θ.
    Z,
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
    let mut paths = Paths::new().input("TABLE", &args.table);
    if let Some(t) = &args.trajectory {
        paths = paths.input("--trajectory", t);
    }
    paths.output("-o", &args.output).check()?;
    let bytes = read_table_bytes(&args.table)?;
    parse_table(&args.table, &bytes)?;
    let decode = |e| anyhow::Error::new(e).context(format!("decoding '{}'", args.table.display()));
    let s = read_back_scheduled(&bytes).map_err(decode)?;
    let pieces = s.pieces.len();
    let chosen: Option<usize> = match args.piece.as_deref() {
        None | Some("all") => None,
        Some(text) => Some(text.trim().parse::<usize>().map_err(|_| {
            anyhow::anyhow!("--piece {text:?}: give a piece index (0-based) or `all`")
        })?),
    };
    if let Some(i) = chosen {
        if i >= pieces {
            bail!(
                "--piece {i}: the table has {pieces} scheduling piece{} (give 0..={})",
                if pieces == 1 { "" } else { "s" },
                pieces - 1
            );
        }
    }
    let rt = Table::parse(&bytes)
        .map_err(|e| anyhow::anyhow!("decoding '{}': {e}", args.table.display()))?;
    let nz = s.nz;
    let slice = match &args.slice {
        Some(text) => Slice::parse(text, nz)?,
        None => Slice::default_for(nz)?,
    };
    let law = match args.law {
        Some(0) => bail!("--law counts input components from 1"),
        other => other.map(|k| k - 1),
    };
    let trajectory = match &args.trajectory {
        Some(p) => Some(read_trajectory(p, nz)?),
        None => None,
    };
    let name = args
        .table
        .file_stem()
        .map_or_else(|| "table".into(), |s| s.to_string_lossy().into_owned());
    let options = |piece: usize, colouring: Colouring, space: Space| PlotOptions {
        name: name.clone(),
        slice: slice.clone(),
        colouring,
        grid: args.grid as usize,
        trajectory: trajectory.clone(),
        piece: (pieces > 1).then_some((piece, pieces)),
        space,
    };
    // (controller, options) of every panel.
    let mut panels = Vec::new();
    match args.space {
        SpaceArg::Z => {
            let Some(text) = &args.theta else {
                bail!("--space z needs --theta T1,...,T{} (the θ at which the partition over z is drawn)", s.ntheta);
            };
            if chosen.is_some() {
                bail!("--space z draws the piece that --theta selects: leave out --piece");
            }
            let theta = parse_theta(text)?;
            let bad = |e: mpc_runtime::EvalError| anyhow::anyhow!("--theta {text}: {e}");
            let th = rt.normalise_theta(&theta).map_err(bad)?[..s.ntheta].to_vec();
            let loc = rt.locate_piece(&theta).map_err(bad)?;
            let piece = &s.pieces[loc.piece];
            let (a, f) = zhat_map(&s.a_vertices, &s.f_vertices, &th);
            let c = in_z_space(&piece.controller, &a, &f);
            let colouring = match law {
                Some(k) => Colouring::Input {
                    k,
                    theta: loc.lambda[..piece.vertices.len()].to_vec(),
                },
                None if args.value => Colouring::Value,
                None => Colouring::Law,
            };
            panels.push((c, options(loc.piece, colouring, Space::Z { theta: th })));
        }
        SpaceArg::Zhat => {
            let drawn: Vec<usize> = match chosen {
                Some(i) => vec![i],
                None => (0..pieces).collect(),
            };
            if args.theta.is_some() && law.is_none() {
                bail!("--theta needs --law K (or --space z)");
            }
            if args.theta.is_some() && drawn.len() > 1 {
                bail!(
                    "--theta with a table of {pieces} scheduling pieces needs --piece I (the piece θ lies in)"
                );
            }
            for i in drawn {
                let piece = &s.pieces[i];
                let c = &piece.controller;
                let colouring = match law {
                    _ if args.value => Colouring::Value,
                    Some(k) => Colouring::Input {
                        k,
                        theta: match &args.theta {
                            // λ in the piece by the runtime's piece rule: θ must select
                            // the plotted piece.
                            Some(t) if pieces > 1 => {
                                let not_in = |why: String| {
                                    anyhow::anyhow!(
                                        "--theta {t} is not in piece {i} (vertices {:?}): {why}; give θ in the plotted piece",
                                        piece.vertices
                                    )
                                };
                                let loc = rt
                                    .locate_piece(&parse_theta(t)?)
                                    .map_err(|e| not_in(e.to_string()))?;
                                if loc.piece != i {
                                    return Err(not_in(format!(
                                        "the runtime evaluates it in piece {}",
                                        loc.piece
                                    )));
                                }
                                loc.lambda[..piece.vertices.len()].to_vec()
                            }
                            Some(t) => parse_theta(t)?,
                            None => vec![1.0 / c.ntheta as f64; c.ntheta],
                        },
                    },
                    None => Colouring::Law,
                };
                panels.push((c.clone(), options(i, colouring, Space::Zhat)));
            }
        }
    }
    let mut scenes = Vec::with_capacity(panels.len());
    let (mut regions, mut unbounded) = (0, 0);
    for (c, opts) in &panels {
        let sc = scene(c, opts)?;
        regions += c.regions.len();
        unbounded += sc.unbounded;
        scenes.push(sc);
    }
    let drawn: usize = scenes.iter().map(|sc| sc.polygons.len()).sum();
    let image = if scenes.len() == 1 {
        render(&scenes[0], format)?
    } else {
        let heading = format!(
            "{name}: {pieces} scheduling pieces, one partition each, {regions} regions in all (--piece I draws one)"
        );
        let columns = (scenes.len() as f64).sqrt().ceil() as usize;
        render_grid(&scenes, &heading, columns, format)?
    };
    super::files::write_output(&image, &args.output)?;
    let cut = if unbounded > 0 {
        format!(", {unbounded} unbounded (cut at the view box)")
    } else {
        String::new()
    };
    let of_pieces = if scenes.len() > 1 {
        format!(" in {} pieces", scenes.len())
    } else {
        String::new()
    };
    eprintln!(
        "{drawn} of {regions} regions drawn{of_pieces}{cut} -> {}",
        args.output.display()
    );
    Ok(ExitCode::SUCCESS)
}
