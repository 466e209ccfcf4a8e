//! The trainer's library: dataset reading (HDF5), the learners and their loop, evaluation.
//! The `rlsysid` binary is a thin command line over it.
//!
//! The layers, each using only those above it: [`atomic`] (atomic writes and output
//! checks) and [`data`] (the datasets); [`provenance`] (a run's data files by content);
//! [`learn`] (the learners and their loop); [`control`] (policies learned offline inside a
//! model); [`eval`] (rollout evaluation, reports, plots).

pub mod atomic;
pub mod control;
pub mod data;
pub mod eval;
pub mod learn;
pub mod provenance;
