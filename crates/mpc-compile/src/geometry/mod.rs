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

pub use double_description::{affine_rank, Cut, DoubleDescription, Generator};
pub use hull::{ConvexHull, HullError, HullFacet, Insertion};
pub use polygon::{clip_half_plane, convex_hull, cross, diameter, EdgeSource, Polygon};
pub(crate) use polytope::next_subset;
pub use polytope::{
    box_vertices, Extent, GeometryError, HPolytope, GEOMETRY_BIG, MAX_BOX_VERTEX_DIM,
    MAX_VERTEX_DIM, MAX_VERTEX_SUBSETS,
};
pub use simplex::{point_of, sample_simplex, unit_index};
