//! Polyhedral helpers on H-polytopes `{x : A x <= b}`: normalisation, Chebyshev
//! ball, redundancy removal, membership. All LPs go through the exact simplex.

mod polygon;
mod polytope;

pub use polygon::{EdgeSource, Polygon};
pub use polytope::{HPolytope, GEOMETRY_BIG};
