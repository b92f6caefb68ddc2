//! Polyhedral helpers on H-polytopes `{x : A x <= b}`: normalisation, Chebyshev
//! ball, redundancy removal, membership (all LPs go through the exact simplex), emptiness,
//! extent and brute-force vertices (through the reference LP), the incremental double
//! description used by the value-function exploration, convex polygons in the plane, and
//! the incremental convex hull in any dimension (the approximate DP past two states).

mod double_description;
mod hull;
mod polygon;
mod polytope;
mod simplex;

pub(crate) use double_description::{affine_rank, Cut, DoubleDescription};
pub use hull::{ConvexHull, HullError, HullFacet, Insertion};
pub(crate) use polygon::{clip_half_plane, convex_hull, cross, diameter, EdgeSource, Polygon};
pub(crate) use polytope::next_subset;
pub(crate) use polytope::{box_vertices, GEOMETRY_BIG, MAX_BOX_VERTEX_DIM, MAX_VERTEX_DIM};
pub use polytope::{GeometryError, HPolytope};

pub(crate) use simplex::unit_index;
pub use simplex::{point_of, sample_simplex};
