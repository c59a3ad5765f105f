//! `recoat` for Python: WOMD read without TensorFlow, ReCoAt's examples, the official motion
//! metrics and the rasters, as numpy arrays. A thin layer over the recoat library built without
//! its `network` feature (no Burn): every function releases the GIL while Rust works, and every
//! error is a Python exception carrying the message the CLI prints.

mod arrays;
mod errors;
mod examples;
mod metrics;
mod render;
mod scenario;

use pyo3::prelude::*;

#[pymodule(name = "recoat")]
fn recoat_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("RecoatError", py.get_type::<errors::RecoatError>())?;
    m.add("ReadError", py.get_type::<errors::ReadError>())?;
    m.add(
        "InvalidPredictionsError",
        py.get_type::<errors::InvalidPredictionsError>(),
    )?;
    m.add("MAP_KINDS", scenario::MAP_KINDS.to_vec())?;
    m.add("STATE_FIELDS", scenario::STATE_FIELDS.to_vec())?;
    m.add_class::<scenario::Scenario>()?;
    m.add_class::<scenario::ScenarioIterator>()?;
    m.add_class::<examples::ExampleIterator>()?;
    m.add_function(wrap_pyfunction!(scenario::read, m)?)?;
    m.add_function(wrap_pyfunction!(examples::examples, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::motion_metrics, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::validate_submission, m)?)?;
    m.add_function(wrap_pyfunction!(render::render, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
