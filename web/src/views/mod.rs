//! The views: one file per part of the window, each a function (or, where it keeps
//! something between frames, a small struct) that draws from the [`Playground`] and
//! changes it only through its setters, the way a user would.
//!
//! A view returns where it drew what the browser test looks for (a button's rect, the
//! plots' area) instead of recording it: the app gathers those into the test signals once,
//! after the frame ([`crate::signals::Drawn`]), so no view knows the test exists.
//!
//! The window: [`controls`] at the top ([`system`], [`episode`]'s picker, [`files`],
//! [`variables`], [`legend`] with the [`bands`] toggle, and the last load's message), under
//! them the episode's name with previous / next ([`episode`]'s stepper) and the time
//! ([`playback`]: play / pause, speed, the timeline with both panels' resets), then two
//! [`panel`]s side by side (the horizon, the [`body`] view, the [`scores`] on the episode and
//! over the file with each ensemble's band numbers from [`bands`], and the [`plots`] with the
//! time's cursor), and the [`drop_overlay`] while files hover over the window. The
//! [`system`] row's view switch shows instead of the panels the [`simulator`]: a policy
//! driving a model closed-loop beside its real run.
//!
//! [`Playground`]: crate::state::Playground

pub mod bands;
pub mod body;
pub mod controls;
pub mod drop_overlay;
pub mod episode;
pub mod files;
pub mod legend;
pub mod panel;
pub mod playback;
pub mod plots;
pub mod scores;
pub mod simulator;
pub mod system;
pub mod variables;
