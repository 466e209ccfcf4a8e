//! Files read outside the frame, waiting for the next one.
//!
//! The browser reads files asynchronously: what the file dialog chose, or a file dropped
//! on the page, arrives after the frame that asked for it, from a task that cannot borrow
//! the app. So the reader pushes here and the app takes everything at its next frame
//! ([`Inbox::deliver_to`]). Natively, dropped files are read at once and take the same
//! path, so every file ends in [`Playground::load_read`] whichever way it came.
//!
//! A bundled system's files, which the browser fetches when the system is opened
//! ([`crate::bundled`]), come the same way, all of a system at once
//! ([`Inbox::push_system`]), and end in [`Playground::receive_system`].
//!
//! A module of its own, with no user interface in it, because both the app (which empties
//! it) and the browser glue (which fills it) need it and neither may depend on the other
//! for it.

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use crate::bundled::Part;
use crate::state::Playground;

/// A file's name and its bytes, or why it could not be read.
pub type FileRead = (String, Result<Vec<u8>, String>);

/// A bundled system's name, the part of its files, and each file's bytes (in the order of
/// [`BundledSystem::files`](crate::bundled::BundledSystem::files)), or why one could not
/// be fetched.
pub type SystemRead = (String, Part, Vec<Result<Vec<u8>, String>>);

#[derive(Debug, Default)]
struct Queue {
    files: Vec<FileRead>,
    systems: Vec<SystemRead>,
}

/// The queue of files read but not yet loaded. Clones share one queue (the reader's task
/// holds a clone).
#[derive(Clone, Debug, Default)]
pub struct Inbox(Arc<Mutex<Queue>>);

impl Inbox {
    /// Queues a file read (or the reason it could not be read).
    pub fn push(&self, name: String, bytes: Result<Vec<u8>, String>) {
        self.lock().files.push((name, bytes));
    }

    /// Queues a part of a bundled system's files, fetched.
    pub fn push_system(&self, name: String, part: Part, files: Vec<Result<Vec<u8>, String>>) {
        self.lock().systems.push((name, part, files));
    }

    /// Empties the queue of files, oldest first.
    pub fn take(&self) -> Vec<FileRead> {
        std::mem::take(&mut self.lock().files)
    }

    /// Loads every queued system and file into `state`, oldest first (each outcome in
    /// [`Playground::message`]: the last one is what the user reads); true when a bundled
    /// system came.
    pub fn deliver_to(&self, state: &mut Playground) -> bool {
        let systems = std::mem::take(&mut self.lock().systems);
        let came = !systems.is_empty();
        for (name, part, files) in systems {
            state.receive_system(&name, part, files);
        }
        for (name, bytes) in self.take() {
            let _ = state.load_read(&name, bytes);
        }
        came
    }

    /// The queue. A reader that panicked while holding the lock left whole vectors (a
    /// push is one operation), so the data is still good and a file is not worth a crash.
    fn lock(&self) -> MutexGuard<'_, Queue> {
        self.0.lock().unwrap_or_else(PoisonError::into_inner)
    }
}
