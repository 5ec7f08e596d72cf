//! The seeded random source every simulated scene and fault draws from: the
//! workspace's one, kept in `vision` (a pure crate) so test videos share it.
pub use vision::rng::Rng;
