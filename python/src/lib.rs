//! The hevsim vehicle for reinforcement-learning code in Python: a Gymnasium environment over the forward plant
//! (no FMI in the loop), a batch of vehicles stepped in one call, the baselines (ECMS, adaptive and predictive ECMS,
//! the Q-learning controller) and the DP bound on the same vehicle, and the charge-balanced economy of a policy.
//!
//! Everything but the `bindings` module is plain Rust, tested by `cargo test`; the bindings are compiled only with the
//! `python` feature, which maturin turns on.

pub mod baselines;
pub mod batch;
pub mod cycle_feed;
pub mod limits;
pub mod plant_params;
pub mod spaces;
pub mod vehicle;

#[cfg(feature = "python")]
mod bindings;
