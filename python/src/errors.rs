//! recoat's errors as Python exceptions, with the messages the CLI prints (file, record and byte
//! offset for bad input), and Rust work run without the GIL with its panics caught.

use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::{PyErr, create_exception};
use recoat::predict::eval::EvalError;
use recoat::predict::submission::SubmissionError;
use recoat::womd::WomdError;
use std::path::Path;

create_exception!(
    recoat,
    RecoatError,
    PyException,
    "Base of recoat's errors; the message is the one the recoat CLI prints."
);
create_exception!(
    recoat,
    ReadError,
    RecoatError,
    "A WOMD input that cannot be read (missing, not a TFRecord, a corrupt record). `path`, \
     `record` and `offset` say where (None where they do not apply)."
);
create_exception!(
    recoat,
    InvalidPredictionsError,
    RecoatError,
    "Predictions or a submission that do not fit the scenarios; `problems` lists what is wrong."
);

/// Everything a binding can fail with, carried out of the GIL-free part and raised after it.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Womd(#[from] WomdError),
    #[error(transparent)]
    Eval(#[from] EvalError),
    #[error(transparent)]
    Submission(#[from] SubmissionError),
    /// Any other error of the library, by its message and its causes'.
    #[error("{0}")]
    Recoat(String),
    /// A bad argument (shape, name): a `ValueError`.
    #[error("{0}")]
    Argument(String),
    #[error("internal error (a bug in recoat, please report it): {0}")]
    Panic(String),
}

impl Error {
    /// A library error that needs no exception class of its own.
    pub fn other(error: impl std::error::Error) -> Self {
        Self::Recoat(recoat::errors::chain(&error))
    }
}

/// Runs `work` with the GIL released; a panic becomes an [`Error::Panic`] instead of crossing
/// into Python.
pub fn without_gil<T: Send>(
    py: Python<'_>,
    work: impl FnOnce() -> Result<T, Error> + Send,
) -> Result<T, Error> {
    py.detach(|| recoat::worker::catch_panic(work).unwrap_or_else(|m| Err(Error::Panic(m))))
}

/// The WOMD error inside `error`, if it is one of reading the data.
fn womd_error(error: &Error) -> Option<&WomdError> {
    match error {
        Error::Womd(e) | Error::Eval(EvalError::Womd(e)) => Some(e),
        Error::Submission(SubmissionError::Scenarios(e))
        | Error::Eval(EvalError::Submission(SubmissionError::Scenarios(e))) => Some(e),
        _ => None,
    }
}

/// Where a WOMD error happened: file, record index and byte offset, as far as known.
fn location(error: &WomdError) -> (Option<&Path>, Option<u64>, Option<u64>) {
    match error {
        WomdError::Decode {
            path,
            index,
            offset,
            ..
        } => (Some(path), Some(*index), Some(*offset)),
        WomdError::Record { path, source } => (Some(path), Some(source.index), Some(source.offset)),
        WomdError::Io { path, .. } | WomdError::Empty(path) | WomdError::Missing(path) => {
            (Some(path), None, None)
        }
        WomdError::Pattern { .. } => (None, None, None),
    }
}

/// The problems of predictions that do not fit, if `error` is that.
fn problems(error: &Error) -> Option<Vec<String>> {
    match error {
        Error::Eval(EvalError::Invalid { problems, .. })
        | Error::Submission(SubmissionError::Invalid(problems))
        | Error::Eval(EvalError::Submission(SubmissionError::Invalid(problems))) => {
            Some(problems.clone())
        }
        _ => None,
    }
}

impl From<Error> for PyErr {
    fn from(error: Error) -> PyErr {
        // Each error says only its own part; the message holds the causes too.
        let message = recoat::errors::chain(&error);
        if let Error::Argument(_) = error {
            return PyValueError::new_err(message);
        }
        Python::attach(|py| {
            let raised = if let Some(womd) = womd_error(&error) {
                let (path, record, offset) = location(womd);
                let raised = ReadError::new_err(message);
                let value = raised.value(py);
                let attributes = value
                    .setattr("path", path.map(|p| p.display().to_string()))
                    .and(value.setattr("record", record))
                    .and(value.setattr("offset", offset));
                attributes.map(|()| raised)
            } else if let Some(problems) = problems(&error) {
                let raised = InvalidPredictionsError::new_err(message);
                raised
                    .value(py)
                    .setattr("problems", problems)
                    .map(|()| raised)
            } else {
                Ok(RecoatError::new_err(message))
            };
            raised.unwrap_or_else(|e| e)
        })
    }
}
