//! Learning from certificates: sweep datasets of certified certificates
//! and the MetaNN that maps an initial set to certificate coefficients,
//! with online certification of its predictions.

pub mod certify;
pub mod dataset;
pub mod metann;

use crate::exec::function::CompileError;
use crate::model::instance::InstanceError;
use crate::sim::integrate::IntegrationError;
use crate::synth::SynthError;
use crate::verify::certificate::RecordError;
use std::path::{Path, PathBuf};

/// Why a dataset, training, model or certification job failed. [`LearnError::Io`]
/// is the environment's failure; every other variant is the input's.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// A file could not be read, written, locked or renamed.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// What was being done (`read`, `write`, ...).
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The system's error.
        #[source]
        source: std::io::Error,
    },
    /// A line of a dataset file that is not a record.
    #[error("{}:{line}: not a dataset record: {message}", path.display())]
    NotADataset {
        /// The file.
        path: PathBuf,
        /// The line, from 1.
        line: usize,
        /// What is wrong with it.
        message: String,
    },
    /// A model file that is not a reachbc model, or not this problem's.
    #[error("{0}")]
    Model(String),
    /// The problem, the dataset or the arguments do not allow the job.
    #[error("{0}")]
    Invalid(String),
    /// A certificate record that does not fit.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The instance cannot be formed.
    #[error(transparent)]
    Instance(#[from] InstanceError),
    /// Synthesis could not run.
    #[error(transparent)]
    Synth(#[from] SynthError),
    /// A function could not be compiled.
    #[error(transparent)]
    Compile(#[from] CompileError),
    /// A simulated trajectory failed.
    #[error(transparent)]
    Simulation(#[from] IntegrationError),
}

impl From<crate::ir::NoHorizon> for LearnError {
    fn from(e: crate::ir::NoHorizon) -> Self {
        LearnError::Instance(e.into())
    }
}

impl LearnError {
    /// An I/O failure on `path`.
    pub fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> LearnError {
        let path = path.to_path_buf();
        move |source| LearnError::Io {
            action,
            path,
            source,
        }
    }
}
