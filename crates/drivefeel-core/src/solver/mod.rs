//! The numerics: the integrator trait and the project's integrators (a variable-order BDF, the
//! default, and Dormand-Prince 5(4)), their Newton matrix and its LU factorization, the
//! state-event search on an integrator's dense output, and diffsol's BDF as the reference
//! (cargo feature `diffsol`). They see the equations only through the trait of
//! `integrator.rs`: nothing here knows the mechanical network.

pub mod bdf;
#[cfg(feature = "diffsol")]
pub mod diffsol_bdf;
pub mod dopri;
pub mod integrator;
pub mod linalg;
pub mod newton_matrix;
pub mod roots;
