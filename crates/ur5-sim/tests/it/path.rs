//! The paper's world frame and reference path.

use crate::common::{max_abs_diff, ur5};
use ur5_sim::model::math3::norm;
use ur5_sim::model::se3::log;
use ur5_sim::simulation::path::{JointPath, QuinticScaling, PAPER_EE_END, PAPER_EE_START};

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    norm([a[0] - b[0], a[1] - b[1], a[2] - b[2]])
}

#[test]
fn end_effector_starts_and_ends_at_the_paper_points() {
    let r = ur5();
    let path = JointPath::paper(&r, 4.0).unwrap_or_else(|e| panic!("{e}"));
    let start = path.at(&r, 0.0).unwrap_or_else(|e| panic!("{e}")).x_d.trans;
    let end = path.at(&r, 4.0).unwrap_or_else(|e| panic!("{e}")).x_d.trans;
    let (ds, de) = (dist(start, PAPER_EE_START), dist(end, PAPER_EE_END));
    eprintln!(
        "start {start:?} ({:.3} mm off), end {end:?} ({:.3} mm off)",
        ds * 1e3,
        de * 1e3
    );
    assert!(ds < 2e-3 && de < 2e-3);
}

#[test]
fn world_frame_maps_base_axes_as_stated() {
    let t = ur5_sim::simulation::path::paper_world_base();
    // world x = base y, world y = −base x.
    let p = t.act_point([1.0, 0.0, 0.0]);
    let o = t.trans;
    assert!(max_abs_diff(&[p[0] - o[0], p[1] - o[1], p[2] - o[2]], &[0.0, -1.0, 0.0]) < 1e-15);
    let p = t.act_point([0.0, 1.0, 0.0]);
    assert!(max_abs_diff(&[p[0] - o[0], p[1] - o[1], p[2] - o[2]], &[1.0, 0.0, 0.0]) < 1e-15);
}

#[test]
fn quintic_scaling_is_smooth_and_consistent() {
    let s = QuinticScaling::new(2.5).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.eval(0.0), (0.0, 0.0, 0.0));
    assert_eq!(s.eval(2.5), (1.0, 0.0, 0.0));
    assert_eq!(s.eval(-1.0), (0.0, 0.0, 0.0));
    assert_eq!(s.eval(9.0), (1.0, 0.0, 0.0));
    let (mid, _, mid_acc) = s.eval(1.25);
    assert!((mid - 0.5).abs() < 1e-15 && mid_acc.abs() < 1e-12);
    let h = 1e-6;
    for k in 1..50 {
        let t = 2.5 * k as f64 / 50.0;
        let (p, v, a) = s.eval(t);
        let (pp, vp, _) = s.eval(t + h);
        let (pm, vm, _) = s.eval(t - h);
        assert!(((pp - pm) / (2.0 * h) - v).abs() < 1e-8);
        assert!(((vp - vm) / (2.0 * h) - a).abs() < 1e-7);
        assert!((0.0..=1.0).contains(&p));
    }
    assert!(QuinticScaling::new(0.0).is_err());
    assert!(QuinticScaling::new(f64::NAN).is_err());
}

#[test]
fn target_twist_and_derivative_match_finite_differences() {
    let r = ur5();
    let path = JointPath::paper(&r, 3.0).unwrap_or_else(|e| panic!("{e}"));
    let h = 1e-5;
    let mut worst_u: f64 = 0.0;
    let mut worst_du: f64 = 0.0;
    for k in 1..30 {
        let t = 3.0 * k as f64 / 30.0;
        let now = path.at(&r, t).unwrap_or_else(|e| panic!("{e}"));
        let next = path.at(&r, t + h).unwrap_or_else(|e| panic!("{e}"));
        let prev = path.at(&r, t - h).unwrap_or_else(|e| panic!("{e}"));
        // u = X_d⁻¹ Ẋ_d: central difference through the logarithm.
        let up = log(&now.x_d.inverse().mul(&next.x_d));
        let um = log(&now.x_d.inverse().mul(&prev.x_d));
        let fd_u: Vec<f64> = (0..6).map(|i| (up[i] - um[i]) / (2.0 * h)).collect();
        worst_u = worst_u.max(max_abs_diff(&fd_u, &now.twist));
        let fd_du: Vec<f64> = (0..6)
            .map(|i| (next.twist[i] - prev.twist[i]) / (2.0 * h))
            .collect();
        worst_du = worst_du.max(max_abs_diff(&fd_du, &now.twist_dot));
    }
    eprintln!("u vs log-FD {worst_u:e}, u̇ vs FD {worst_du:e}");
    assert!(worst_u < 1e-8 && worst_du < 1e-7);
    // At rest at both ends.
    for t in [0.0, 3.0] {
        let p = path.at(&r, t).unwrap_or_else(|e| panic!("{e}"));
        assert!(p.twist.iter().chain(&p.twist_dot).all(|x| x.abs() < 1e-15));
    }
}
