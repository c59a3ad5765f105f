//! Between Rust buffers and numpy: arrays handed over without a copy, arguments taken in any
//! numeric dtype and path arguments in any of the forms Python code passes them.

use numpy::{Element, PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyString;
use std::path::PathBuf;

/// A numpy array of `shape` that takes over `data` (row-major), without copying it.
pub fn array<'py, T: Element>(
    py: Python<'py>,
    data: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let flat = PyArray1::from_vec(py, data);
    Ok(flat.reshape(shape.to_vec())?.into_any())
}

/// An argument as a C-contiguous numpy array of `dtype` (converted if it is another one), with
/// its values and shape.
pub fn values<T: Element + Copy>(
    argument: &Bound<'_, PyAny>,
    dtype: &str,
    name: &str,
) -> PyResult<(Vec<T>, Vec<usize>)> {
    let numpy = argument.py().import("numpy")?;
    let converted = numpy
        .call_method1("ascontiguousarray", (argument, dtype))
        .map_err(|e| PyValueError::new_err(format!("{name}: {e}")))?;
    let array = converted.cast_into::<numpy::PyArrayDyn<T>>()?;
    let shape = array.shape().to_vec();
    Ok((array.readonly().as_slice()?.to_vec(), shape))
}

/// Files, directories or glob patterns: one `str` or `os.PathLike`, or a sequence of them.
pub fn paths(argument: &Bound<'_, PyAny>) -> PyResult<Vec<PathBuf>> {
    if argument.is_instance_of::<PyString>() || argument.hasattr("__fspath__")? {
        return Ok(vec![argument.extract()?]);
    }
    let paths: Vec<PathBuf> = argument
        .try_iter()?
        .map(|p| p?.extract())
        .collect::<PyResult<_>>()?;
    if paths.is_empty() {
        return Err(PyValueError::new_err("no input files given"));
    }
    Ok(paths)
}
