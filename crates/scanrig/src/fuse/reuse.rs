//! [`with_reused`]: buffers a thread keeps from one call to the next.
//!
//! Fusion's intermediate arrays (the projected returns, the mesh, a band of the z-buffer)
//! are megabytes per sweep; allocating them afresh costs page faults and copies on growth
//! every sweep. Each thread keeps its own in a thread-local and refills it, so once a
//! thread has fused a sweep, the next allocates nothing but its outputs.

use std::cell::RefCell;
use std::thread::LocalKey;

/// Runs `f` with this thread's `T` from `key`. A call nested inside another on the same
/// thread (a rayon job stolen while the first waits) gets a fresh `T` rather than fail.
pub(crate) fn with_reused<T: Default, R>(
    key: &'static LocalKey<RefCell<T>>,
    f: impl FnOnce(&mut T) -> R,
) -> R {
    key.with(|cell| match cell.try_borrow_mut() {
        Ok(mut kept) => f(&mut kept),
        Err(_) => f(&mut T::default()),
    })
}
