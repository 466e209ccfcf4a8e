//! The trainer's library: dataset reading (HDF5), the learners and their loop, evaluation.
//! The `rlsysid` binary is a thin command line over it.

pub mod atomic;
pub mod data;
pub mod eval;
pub mod learn;
