//! The playground's state, with no user interface in it: what is loaded (models,
//! episodes), what the user chose ([`Settings`], persisted), and the rollouts of the two
//! panels ([`Panel`], recomputed whenever what they depend on changes and advanced a few
//! forward passes at a time by [`Playground::step`]).
//!
//! Every way in (bundled content, a file dialog, a dropped file, the native path field)
//! goes through [`Playground::load_bytes`] (through [`Playground::load_read`] when reading
//! the file could itself fail), which either loads the file or leaves everything as it was
//! and says why in [`Playground::message`].
//!
//! Each finished model rollout comes with the trivial predictor *hold* (q stays at the
//! state of the last reset) on the same episode and horizon, measured in that model's
//! scaling ([`ModelRun::hold`]), so every panel can say whether the model beats "nothing
//! moves" ([`ModelRun::skill`]).
//!
//! Every loaded model is an [`Ensemble`](rlsysid_core::Ensemble) (a plain model file is
//! one of one member, rolled out exactly as before, a few forward passes at a time). An
//! ensemble of several members is rolled out by the core
//! ([`Ensemble::rollout`](rlsysid_core::Ensemble::rollout)) when its turn comes, and its
//! finished run carries a [`Band`]: the members' spread σ per row and position, the band
//! center ± z·σ at the 50 % and 90 % levels ([`BandLevel`]), and how honest it was on the
//! panel's episode (the core's [`CalibrationAcc`](rlsysid_core::CalibrationAcc): coverage,
//! predicted against actual error).
//!
//! Beside the two panels, each panel's models are scored over every episode of the file
//! ([`FileScores`]: the numbers `rlsysid eval` reports, by the same engine, computed after
//! the panels' rollouts a time budget at a time), and one clock ([`Playback`]) says which row
//! the body view draws and the plots' cursor marks ([`Scene`]: the true row and each model's
//! predicted row at that time).
//!
//! One module per thing held, each depending only on those above it: [`settings`] (what
//! the user chose, persisted), [`loaded`] (the files loaded and the outcome of the last
//! load), [`band`] (an ensemble's spread and its calibration), [`run`] (one model's
//! rollout, advanced a chunk at a time), [`panel`] (a horizon and its runs),
//! [`file_scores`] (the models over the whole file), [`playback`] (the time shown),
//! [`playground`] (the whole state: choices, recomputation, stepping), [`scene`] (what the
//! body view draws at the time shown, and the episode's name and level), [`load`] (every way
//! a file comes in, and why one is refused), [`bench`] (timing the core's rollout),
//! [`simulator`] (the model as a simulator: a policy drives it closed-loop beside the
//! policy's real run; before [`playground`], which holds one) and [`simulating`] (its
//! choices and stepping on the playground). The
//! names are re-exported here, so a caller says `state::Playground` whichever file holds it.

pub mod band;
pub mod bench;
pub mod file_scores;
pub mod load;
pub mod loaded;
pub mod panel;
pub mod playback;
pub mod playground;
pub mod run;
pub mod scene;
pub mod settings;
pub mod simulating;
pub mod simulator;

pub use crate::bundled::PolicyLevel;
pub use band::{Band, BandCurves, BandLevel};
pub use bench::BenchRow;
pub use file_scores::{EpisodeScore, FileScores, ModelFileScore};
pub use loaded::{colour_slot, Loaded, LoadedEpisodes, LoadedModel, Message, ModelKind, FIRST_SPARE_COLOUR};
pub use panel::Panel;
pub use playback::{since_reset, Playback, SPEEDS};
pub use playground::{DoneEvent, Playground};
pub use run::{ModelRun, PendingRun, RunCell, RunOwner, RunState};
pub use scene::{EpisodeInfo, Ghost, Scene};
pub use settings::{Settings, DEFAULT_HORIZONS, MAX_HORIZON};
pub use simulator::{LoadedPolicy, SimChoice, Simulation, View};
