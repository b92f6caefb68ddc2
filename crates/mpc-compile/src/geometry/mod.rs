//! Polyhedral helpers on H-polytopes `{x : A x <= b}`: normalisation, Chebyshev
//! ball, redundancy removal, membership (all LPs go through the exact simplex), and
//! the incremental double description used by the value-function exploration.

mod double_description;
mod polygon;
mod polytope;
mod simplex;

pub use double_description::{affine_rank, Cut, DoubleDescription, Generator};
pub use polygon::{EdgeSource, Polygon};
pub use polytope::{HPolytope, GEOMETRY_BIG};
pub use simplex::{point_of, sample_simplex, unit_index};
