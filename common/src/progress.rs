//! Progress reporting from library code.
//!
//! Libraries never draw: a long operation takes a `&dyn Progress` and calls
//! [`Progress::update`] with the units done so far and the total. Work made of
//! named parts that run side by side (the three runs of a row decoding at once)
//! asks for one [`Progress::task`] per part, so a display can show them as
//! separate bars. The CLI passes an object that moves indicatif bars; tests and
//! library users pass [`NoProgress`] or a closure (`Fn(u64, u64) + Sync`
//! implements the trait; its tasks report nothing).
//!
//! ```
//! use orchard_common::{NoProgress, Progress};
//! use std::sync::atomic::{AtomicU64, Ordering};
//!
//! fn work(progress: &dyn Progress) {
//!     for i in 1..=4 {
//!         progress.update(i, 4);
//!     }
//! }
//! let last = AtomicU64::new(0);
//! work(&|done: u64, _total: u64| last.store(done, Ordering::Relaxed));
//! assert_eq!(last.load(Ordering::Relaxed), 4);
//! work(&NoProgress);
//! // A part of the work of a closure-based progress reports nothing.
//! work(&*(&|_: u64, _: u64| {}).task("A1 baseline"));
//! ```

/// Receives `done` of `total` units as a long operation advances.
///
/// `total` is 0 when the size of the work is not known in advance. Calls may come
/// from several threads at once (hence `Sync`); `done` never decreases within one
/// operation.
pub trait Progress: Sync {
    /// `done` of `total` units are finished.
    fn update(&self, done: u64, total: u64);

    /// A named part of the work (e.g. `"A1 baseline"`), reported on its own; it
    /// ends when the returned value is dropped. The default reports nothing.
    fn task(&self, _name: &str) -> Box<dyn Progress + '_> {
        Box::new(NoProgress)
    }
}

impl<F: Fn(u64, u64) + Sync> Progress for F {
    fn update(&self, done: u64, total: u64) {
        self(done, total);
    }
}

/// A [`Progress`] that ignores every update.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn update(&self, _done: u64, _total: u64) {}
}
