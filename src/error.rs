//! The errors of the library's public API.

use crate::input::FrameError;
use crate::lab::gt::GtError;

/// What can stop a command of the library (a frame that cannot be read is
/// not one: it becomes an `error` event and the stream goes on).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file or stream could not be read or written.
    #[error("{what}: {source}")]
    Io {
        /// The file or stream, for a person (a path, `stdout`, `the event stream`).
        what: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A frame could not be read (from the one-frame readers).
    #[error(transparent)]
    Frame(#[from] FrameError),
    /// A skeleton file, an event stream or an argument is malformed.
    #[error("{what}: {message}")]
    Format {
        /// The file, stream or argument.
        what: String,
        /// What is wrong.
        message: String,
    },
    /// A ground-truth file could not be read.
    #[error(transparent)]
    GroundTruth(#[from] GtError),
    /// A picture could not be drawn.
    #[error("cannot draw {path}: {message}")]
    Render {
        /// The picture's path.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// A stage thread could not start, or stopped by panicking.
    #[error("{0}")]
    Thread(String),
}

impl Error {
    /// An I/O error on `what`.
    pub fn io(what: impl std::fmt::Display, source: std::io::Error) -> Self {
        Error::Io {
            what: what.to_string(),
            source,
        }
    }

    /// A format error in `what`.
    pub fn format(what: impl std::fmt::Display, message: impl std::fmt::Display) -> Self {
        Error::Format {
            what: what.to_string(),
            message: message.to_string(),
        }
    }

    /// Whether this is a write to a pipe whose reader has gone (`| head`):
    /// the consumer has what it wanted, so the command ends quietly.
    pub fn is_broken_pipe(&self) -> bool {
        matches!(self, Error::Io { source, .. } if source.kind() == std::io::ErrorKind::BrokenPipe)
    }
}

/// The library's result type.
pub type Result<T> = std::result::Result<T, Error>;
