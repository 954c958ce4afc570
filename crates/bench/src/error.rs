//! What can go wrong in a benchmark.

use std::path::PathBuf;

/// The harness's result.
pub type Result<T, E = BenchError> = std::result::Result<T, E>;

/// Why a benchmark failed.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A file or directory could not be read or written.
    #[error("{what}")]
    Io {
        /// What was being read or written.
        what: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A command could not be started.
    #[error("could not start {what}")]
    Spawn {
        /// The command, in words.
        what: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A command ended in failure.
    #[error("{what} failed ({status}); the end of its stderr:\n{stderr}")]
    Failed {
        /// The command, in words.
        what: String,
        /// How it ended.
        status: std::process::ExitStatus,
        /// Its last lines on stderr.
        stderr: String,
    },
    /// A command's output was not what the harness reads.
    #[error("{what}: {message}")]
    Output {
        /// Whose output.
        what: String,
        /// What was wrong with it.
        message: String,
    },
    /// A bag could not be analyzed.
    #[error(transparent)]
    Analysis(#[from] flatflow_analysis::AnalysisError),
    /// The benchmarks file has no block for this benchmark.
    #[error(
        "{path} has no `<!-- bench:{name} -->` ... `<!-- /bench:{name} -->` block to update \
         (add one, or pass --no-update)"
    )]
    NoBlock {
        /// The benchmarks file.
        path: PathBuf,
        /// The benchmark's name.
        name: String,
    },
    /// The options make no sense, or the machine or directory cannot run the benchmark.
    #[error("{0}")]
    Options(String),
}

impl BenchError {
    /// An I/O error about `what`.
    pub fn io(what: impl Into<String>, source: std::io::Error) -> Self {
        BenchError::Io {
            what: what.into(),
            source,
        }
    }

    /// Output of `what` the harness cannot read.
    pub fn output(what: impl Into<String>, message: impl Into<String>) -> Self {
        BenchError::Output {
            what: what.into(),
            message: message.into(),
        }
    }
}
