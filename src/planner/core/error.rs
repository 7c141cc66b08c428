//! The planner's one error type. Every error that comes from a file names the
//! file and, where it can, the line or byte offset of the problem.

use std::fmt;
use std::path::PathBuf;

/// Where in a file a problem was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    /// 1-based line number in a text file.
    Line(usize),
    /// 0-based byte offset in a binary file.
    Byte(u64),
    /// The file as a whole (e.g. it is empty).
    File,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Line(n) => write!(f, "line {n}"),
            Location::Byte(n) => write!(f, "byte {n}"),
            Location::File => write!(f, "file"),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The operating system's error is in the message, not chained as a
    /// source: `{:#}` printed it twice ("No such file or directory (os error
    /// 2): No such file or directory (os error 2)").
    #[error("{}: {}", path.display(), human_io(err))]
    Io { path: PathBuf, err: std::io::Error },
    /// A file whose content is malformed, truncated or inconsistent.
    #[error("{}: {at}: {msg}", path.display())]
    Parse {
        path: PathBuf,
        at: Location,
        msg: String,
    },
    /// A file whose format is not known from its extension or content.
    #[error("{}: unknown file format ({msg})", path.display())]
    UnknownFormat { path: PathBuf, msg: String },
    /// Input that is well-formed but unusable (degenerate picks, bad tolerances, ...).
    #[error("{0}")]
    Invalid(String),
    /// A job file that is malformed or refers to something missing.
    #[error("job {}: {msg}", path.display())]
    Job { path: PathBuf, msg: String },
    /// The job is not complete yet: a stage waits for something only the
    /// operator can give (picks, or a pick across the part). Not a failure:
    /// the app shows it as waiting, the CLI refuses the plan with it.
    #[error("{0}")]
    Waiting(String),
    /// The user (or the GUI) asked a long computation to stop.
    #[error("cancelled")]
    Cancelled,
}

pub type Result<T, E = Error> = std::result::Result<T, E>;

/// An operating-system error in words for people: the common kinds said
/// plainly, the system's own text after them (without its "os error N").
pub fn human_io(e: &std::io::Error) -> String {
    use std::io::ErrorKind as K;
    let system = e.to_string();
    let system = match system.find(" (os error") {
        Some(i) => system[..i].to_string(),
        None => system,
    };
    let plain = match e.kind() {
        K::NotFound => "there is no such file or folder (it may have been moved or deleted)",
        K::PermissionDenied => "permission denied: this user may not read or write it",
        K::AlreadyExists => "something of that name is already there",
        K::StorageFull => "the disk is full",
        K::ReadOnlyFilesystem => "it is on a read-only file system",
        K::NotADirectory => "a part of the path is a file, not a folder",
        K::IsADirectory => "it is a folder, not a file",
        K::ResourceBusy => "it is busy (in use by the system, a mount point?)",
        _ => return system,
    };
    format!("{plain} ({system})")
}

impl Error {
    pub fn parse(path: impl Into<PathBuf>, at: Location, msg: impl Into<String>) -> Self {
        Error::Parse {
            path: path.into(),
            at,
            msg: msg.into(),
        }
    }
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            err: source,
        }
    }
    pub fn invalid(msg: impl Into<String>) -> Self {
        Error::Invalid(msg.into())
    }
    pub fn waiting(msg: impl Into<String>) -> Self {
        Error::Waiting(msg.into())
    }
}
