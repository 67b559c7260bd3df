//! Progress reporting for long computations, so front ends can show phases and ETAs.

/// Receives the phases of a computation and how far each has got. Must be thread-safe:
/// work items finish on rayon's threads.
pub trait Progress: Sync {
    /// A new phase named `name` with `total` work items begins.
    fn phase(&self, name: &str, total: u64);
    /// `n` more items of the current phase are done.
    fn advance(&self, n: u64);
}

/// Reports nothing.
pub struct Silent;

impl Progress for Silent {
    fn phase(&self, _: &str, _: u64) {}
    fn advance(&self, _: u64) {}
}
