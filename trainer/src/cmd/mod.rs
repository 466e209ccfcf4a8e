//! One module per subcommand: its arguments and its `run`; [`flags`]: the declared training
//! settings as `train` flags.

pub mod curves;
pub mod ensemble;
pub mod eval;
pub mod export;
pub mod flags;
pub mod hedge;
pub mod info;
pub mod offline;
pub mod report;
pub mod simulate;
pub mod train;
