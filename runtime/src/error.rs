//! The runtime's error type: everything that can fail when a pool or an
//! allocator is set up.
//!
//! Work that runs inside a phase reports failure by panicking; the panic is
//! carried to the caller of the phase (see [`WorkerPool`](crate::WorkerPool)).
//! Only construction returns errors.
//!
//! ```
//! use kdray_runtime::{Error, TaskPool, WorkerPool, MAX_THREADS};
//!
//! let err = WorkerPool::new(MAX_THREADS + 1).unwrap_err();
//! assert!(matches!(err, Error::ThreadCount { requested, max } if requested == MAX_THREADS + 1 && max == MAX_THREADS));
//! assert!(matches!(TaskPool::<u32>::with_capacity(0), Err(Error::Capacity { requested: 0 })));
//! ```

use std::fmt;

/// Why a [`WorkerPool`](crate::WorkerPool), a [`TaskPool`](crate::TaskPool) or
/// a chunk could not be created.
#[derive(Debug)]
#[non_exhaustive]
pub enum Error {
    /// More worker threads were asked for than [`MAX_THREADS`](crate::MAX_THREADS).
    ThreadCount {
        /// The thread count passed to [`WorkerPool::new`](crate::WorkerPool::new).
        requested: usize,
        /// The largest thread count accepted.
        max: usize,
    },
    /// The operating system refused to start a worker thread.
    Spawn(std::io::Error),
    /// A capacity of zero, or one too large to allocate, was asked for
    /// ([`TaskPool::with_capacity`](crate::TaskPool::with_capacity),
    /// [`ChunkStack::try_alloc`](crate::ChunkStack::try_alloc)).
    Capacity {
        /// The number of elements asked for.
        requested: usize,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::ThreadCount { requested, max } => {
                write!(
                    f,
                    "{requested} worker threads requested, at most {max} are supported"
                )
            }
            Error::Spawn(err) => write!(f, "could not spawn a worker thread: {err}"),
            Error::Capacity { requested } if *requested == 0 => {
                write!(
                    f,
                    "a capacity of 0 elements was requested, at least 1 is needed"
                )
            }
            Error::Capacity { requested } => {
                write!(
                    f,
                    "a capacity of {requested} elements could not be allocated"
                )
            }
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Spawn(err) => Some(err),
            Error::ThreadCount { .. } | Error::Capacity { .. } => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_names_the_numbers() {
        let text = Error::ThreadCount {
            requested: 2000,
            max: 1024,
        }
        .to_string();
        assert!(text.contains("2000") && text.contains("1024"), "{text}");
        assert!(Error::Capacity { requested: 0 }
            .to_string()
            .contains("at least 1"));
        assert!(Error::Capacity { requested: 77 }.to_string().contains("77"));
    }

    #[test]
    fn spawn_error_has_a_source() {
        let err = Error::Spawn(std::io::Error::other("no threads left"));
        assert!(std::error::Error::source(&err).is_some());
        assert!(err.to_string().contains("no threads left"));
    }
}
