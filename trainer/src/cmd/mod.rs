//! One module per subcommand: its arguments and its `run`.

pub mod curves;
pub mod ensemble;
pub mod eval;
pub mod export;
pub mod hedge;
pub mod info;
pub mod report;
pub mod train;
