//! Files read outside the frame, waiting for the next one.
//!
//! The browser reads files asynchronously: what the file dialog chose, or a file dropped
//! on the page, arrives after the frame that asked for it, from a task that cannot borrow
//! the app. So the reader pushes here and the app takes everything at its next frame
//! ([`Inbox::deliver_to`]). Natively, dropped files are read at once and take the same
//! path, so every file ends in [`Playground::load_read`] whichever way it came.
//!
//! A module of its own, with no user interface in it, because both the app (which empties
//! it) and the browser glue (which fills it) need it and neither may depend on the other
//! for it.

use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use crate::state::Playground;

/// A file's name and its bytes, or why it could not be read.
pub type FileRead = (String, Result<Vec<u8>, String>);

/// The queue of files read but not yet loaded. Clones share one queue (the reader's task
/// holds a clone).
#[derive(Clone, Debug, Default)]
pub struct Inbox(Arc<Mutex<Vec<FileRead>>>);

impl Inbox {
    /// Queues a file read (or the reason it could not be read).
    pub fn push(&self, name: String, bytes: Result<Vec<u8>, String>) {
        self.lock().push((name, bytes));
    }

    /// Empties the queue, oldest first.
    pub fn take(&self) -> Vec<FileRead> {
        std::mem::take(&mut *self.lock())
    }

    /// Loads every queued file into `state`, oldest first (each outcome in
    /// [`Playground::message`]: the last one is what the user reads).
    pub fn deliver_to(&self, state: &mut Playground) {
        for (name, bytes) in self.take() {
            let _ = state.load_read(&name, bytes);
        }
    }

    /// The queue. A reader that panicked while holding the lock left a whole vector (a
    /// push is one operation), so the data is still good and a file is not worth a crash.
    fn lock(&self) -> MutexGuard<'_, Vec<FileRead>> {
        self.0.lock().unwrap_or_else(PoisonError::into_inner)
    }
}
