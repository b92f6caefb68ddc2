//! Instruction counts per evaluation under callgrind (scripts/callgrind-eval.sh).
//!
//! `count_eval TABLE.bin REPEAT`: picks 1000 points inside the table's partition
//! (z uniform in [-10, 8]^nz, θ uniform on the simplex, fixed seed), then evaluates them
//! REPEAT times. The difference of the instruction counts of REPEAT = k and REPEAT = 0,
//! divided by 1000·k, is the cost of one `Table::evaluate` (of one `Table::evaluate_f32` at
//! the points rounded to `f32`, for an `f32` table).

use mpc_runtime::Table;

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 3 {
        eprintln!("usage: count_eval TABLE.bin REPEAT");
        std::process::exit(2);
    }
    let bytes = std::fs::read(&args[1]).unwrap_or_else(|e| {
        eprintln!("cannot read {}: {e}", args[1]);
        std::process::exit(1)
    });
    let repeat: usize = args[2].parse().unwrap_or_else(|_| {
        eprintln!("REPEAT must be a non-negative integer");
        std::process::exit(2)
    });
    let t = Table::parse(&bytes).unwrap_or_else(|e| {
        eprintln!("table refused: {e}");
        std::process::exit(1)
    });
    let d = t.dims();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut pts = Vec::new();
    let mut u = vec![0.0; d.nu];
    while pts.len() < 1000 {
        let z: Vec<f64> = (0..d.nz).map(|_| -10.0 + 18.0 * rng.next()).collect();
        let theta: Vec<f64> = if t.piece_count() > 1 {
            // θ uniform on a random scheduling piece (θ off the pieces is refused).
            let p = ((rng.next() * t.piece_count() as f64) as usize).min(t.piece_count() - 1);
            let Some(part) = t.partition(p) else { continue };
            let e: Vec<f64> = (0..part.vertex_count())
                .map(|_| -(1.0 - rng.next()).ln())
                .collect();
            let s: f64 = e.iter().sum();
            let mut theta = vec![0.0; d.ntheta];
            for (k, ek) in e.iter().enumerate() {
                if let Some(v) = part.vertex(k) {
                    for (i, th) in theta.iter_mut().enumerate() {
                        *th += ek / s * v.get(i).unwrap_or(0.0);
                    }
                }
            }
            theta
        } else {
            let e: Vec<f64> = (0..d.ntheta).map(|_| -(1.0 - rng.next()).ln()).collect();
            let s: f64 = e.iter().sum();
            e.iter().map(|v| v / s).collect()
        };
        if t.evaluate(&z, &theta, &mut u).is_ok() {
            pts.push((z, theta));
        }
    }
    let mut acc = 0.0;
    if t.precision() == mpc_runtime::Precision::F32 {
        let pts32: Vec<(Vec<f32>, Vec<f32>)> = pts
            .iter()
            .map(|(z, th)| {
                (
                    z.iter().map(|&x| x as f32).collect(),
                    th.iter().map(|&x| x as f32).collect(),
                )
            })
            .collect();
        let mut u32s = vec![0.0f32; d.nu];
        for _ in 0..repeat {
            for (z, theta) in &pts32 {
                if t.evaluate_f32(std::hint::black_box(z), theta, &mut u32s)
                    .is_ok()
                {
                    acc += f64::from(u32s[0]);
                }
            }
        }
    } else {
        for _ in 0..repeat {
            for (z, theta) in &pts {
                if t.evaluate(std::hint::black_box(z), theta, &mut u).is_ok() {
                    acc += u[0];
                }
            }
        }
    }
    println!("{acc}");
}
