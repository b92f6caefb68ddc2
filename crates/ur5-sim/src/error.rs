//! Error types of the crate: [`SimError`], and [`FigureError`] which it wraps.

use thiserror::Error;

/// Everything that can go wrong when building or evaluating a model.
#[derive(Debug, Error)]
pub enum SimError {
    /// The URDF text could not be parsed.
    #[error("URDF parse error: {0}")]
    UrdfParse(String),
    /// The URDF parsed but does not describe a usable serial arm.
    #[error("URDF model error: {0}")]
    Model(String),
    /// A joint-space vector has the wrong length.
    #[error("{what} has {got} entries, the model has {expected} joints")]
    Dimension {
        /// Which argument.
        what: &'static str,
        /// Entries given.
        got: usize,
        /// Joints of the model.
        expected: usize,
    },
    /// A non-finite number was given.
    #[error("{what} contains a non-finite value")]
    NonFinite {
        /// Which argument.
        what: &'static str,
    },
    /// The mass matrix is not positive definite (bad inertias or non-finite state).
    #[error("mass matrix is not positive definite")]
    NotPositiveDefinite,
    /// A parameter is out of its valid range.
    #[error("invalid parameter: {0}")]
    Parameter(String),
    /// A setting outside its documented range.
    #[error("invalid parameter: {0}")]
    ParameterRange(#[source] crate::study::run::RangeError),
    /// A command-line option is out of its documented range (exit status 2, as clap's usage
    /// errors); the message names the option and the range.
    #[error("{0}")]
    Usage(String),
    /// A command-line option outside its documented range (exit status 2, as [`Self::Usage`]).
    #[error("{0}")]
    UsageRange(#[source] crate::study::run::RangeError),
    /// A file (table, URDF) could not be read or was refused; the message names it and the fix.
    #[error("{0}")]
    Input(String),
    /// A stored table is not the one its controller role expects.
    #[error(transparent)]
    Table(#[from] crate::control::table_check::TableCheckError),
    /// An output file or directory could not be written; the message names it and the fix.
    #[error("{0}")]
    Output(String),
    /// A closed-loop run cannot be evaluated (e.g. a table fell back too often).
    #[error("{0}")]
    Evaluation(String),
    /// A figure could not be drawn or written.
    #[error(transparent)]
    Figure(#[from] FigureError),
}

impl SimError {
    /// Exit status of the command line for this error: 2 for usage errors (as clap's), 1 for
    /// everything else.
    pub fn exit_code(&self) -> u8 {
        match self {
            SimError::Usage(_) | SimError::UsageRange(_) => 2,
            _ => 1,
        }
    }
}

/// Why a figure could not be written.
#[derive(Debug, Error)]
pub enum FigureError {
    /// `panels` was empty.
    #[error("a figure needs at least one panel")]
    NoPanels,
    /// plotters, the font or the PNG encoder failed.
    #[error("drawing failed: {0}")]
    Draw(String),
    /// Writing a file failed.
    #[error("writing {path}: {source}")]
    Io {
        /// Target file.
        path: String,
        /// Underlying error.
        source: std::io::Error,
    },
}
