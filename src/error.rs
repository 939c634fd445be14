//! The one error type of kdray: every public function that takes user data
//! returns it instead of panicking.

use std::fmt;
use std::path::PathBuf;

/// Everything that can go wrong when kdray is handed data.
#[derive(Debug)]
#[non_exhaustive]
pub enum Error {
    /// A vertex has a NaN or infinite coordinate.
    NonFiniteVertex {
        /// Index of the first bad vertex.
        vertex: usize,
        /// Its coordinates as given.
        position: [f32; 3],
    },
    /// A triangle refers to a vertex that does not exist.
    IndexOutOfRange {
        /// Index of the first bad triangle.
        triangle: usize,
        /// The offending vertex index.
        index: u32,
        /// How many vertices the mesh has.
        vertex_count: usize,
    },
    /// Other bad geometry (too many triangles, mismatched arrays, ...).
    Geometry(String),
    /// A configuration value is out of its valid range.
    Config {
        /// The name of the field.
        field: &'static str,
        /// What is wrong with it.
        message: String,
    },
    /// A file could not be read or written.
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A file could be read but not understood.
    Parse {
        /// The file.
        path: PathBuf,
        /// The line, when known (1-based).
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// A build would exceed a resource limit set in the configuration.
    ResourceLimit {
        /// What ran out.
        what: &'static str,
        /// The limit, in the unit of `what`.
        limit: u64,
        /// How much the build asked for.
        requested: u64,
    },
    /// A tree broke one of its invariants (found by the validator).
    InvalidTree {
        /// The node where it was found.
        node: usize,
        /// Which invariant, and how.
        message: String,
    },
    /// The thread runtime refused (thread count, task-pool capacity, spawn).
    Runtime(kdray_runtime::Error),
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::NonFiniteVertex { vertex, position } => write!(
                f,
                "vertex {vertex} has a non-finite coordinate ({}, {}, {})",
                position[0], position[1], position[2]
            ),
            Error::IndexOutOfRange {
                triangle,
                index,
                vertex_count,
            } => write!(
                f,
                "triangle {triangle} refers to vertex {index}, but the mesh has {vertex_count} vertices"
            ),
            Error::Geometry(message) => write!(f, "bad geometry: {message}"),
            Error::Config { field, message } => write!(f, "bad configuration: {field}: {message}"),
            Error::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Error::Parse {
                path,
                line: Some(line),
                message,
            } => write!(f, "{}:{line}: {message}", path.display()),
            Error::Parse {
                path,
                line: None,
                message,
            } => write!(f, "{}: {message}", path.display()),
            Error::ResourceLimit {
                what,
                limit,
                requested,
            } => write!(
                f,
                "resource limit: {what} would reach {requested}, over the limit of {limit}"
            ),
            Error::InvalidTree { node, message } => write!(f, "invalid tree at node {node}: {message}"),
            Error::Runtime(e) => write!(f, "thread runtime: {e}"),
        }
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(source),
            Error::Runtime(e) => Some(e),
            _ => None,
        }
    }
}

impl From<kdray_runtime::Error> for Error {
    fn from(e: kdray_runtime::Error) -> Self {
        Error::Runtime(e)
    }
}

/// Shorthand for results of kdray.
pub type Result<T, E = Error> = std::result::Result<T, E>;
