//! `recoat.examples`: ReCoAt's inputs per agent to predict, built by the training's own feed
//! (`recoat::data::feed`: worker threads that read, decode and build features and rasters side
//! by side, in an order that does not depend on their number).

use crate::arrays::{array, paths};
use crate::errors::{Error, without_gil};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use recoat::data::feed::{Fed, ScenarioFeed};
use recoat::data::{DataConfig, DataError, Example};
use recoat::features::{HISTORY_STEPS, MAX_NEIGHBORS, MAX_PATHS, PATH_POINTS};
use recoat::raster::RASTER_SIZE;
use recoat::womd::timing::PREDICTION_POINTS;
use recoat::womd::{AgentType, expand_inputs};
use std::collections::VecDeque;
use std::sync::Mutex;

/// The feed and what it has met so far.
struct Progress {
    feed: ScenarioFeed,
    /// The current scenario's examples not yet handed out.
    ready: VecDeque<Example>,
    scenarios: usize,
    skipped_agents: usize,
    corrupt_records: Vec<String>,
}

impl Progress {
    /// The next example, reading on through scenarios without any.
    fn next(&mut self) -> Result<Option<Example>, Error> {
        loop {
            if let Some(example) = self.ready.pop_front() {
                return Ok(Some(example));
            }
            match self.feed.next() {
                None => return Ok(None),
                Some(Fed::Scenario { examples, skipped }) => {
                    self.scenarios += 1;
                    self.skipped_agents += skipped;
                    self.ready.extend(examples);
                }
                Some(Fed::Corrupt(message)) => self.corrupt_records.push(message),
                Some(Fed::Failed(DataError::Womd(e))) => return Err(e.into()),
                Some(Fed::Failed(e)) => return Err(Error::other(e)),
            }
        }
    }
}

/// The examples of the agents to predict of one type, one dict of numpy arrays each.
#[pyclass(module = "recoat")]
pub struct ExampleIterator {
    progress: Mutex<Progress>,
}

impl ExampleIterator {
    fn with_progress<T>(&self, read: impl FnOnce(&Progress) -> T) -> PyResult<T> {
        let progress = self.progress.lock().map_err(Error::other)?;
        Ok(read(&progress))
    }
}

#[pymethods]
impl ExampleIterator {
    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let next = without_gil(py, || self.progress.lock().map_err(Error::other)?.next())?;
        next.map(|example| example_dict(py, example)).transpose()
    }

    /// Scenarios read so far.
    #[getter]
    fn scenarios(&self) -> PyResult<usize> {
        self.with_progress(|p| p.scenarios)
    }

    /// Agents to predict (of the type) that got no example: no valid current state.
    #[getter]
    fn skipped_agents(&self) -> PyResult<usize> {
        self.with_progress(|p| p.skipped_agents)
    }

    /// The corrupt records skipped (with `skip_corrupt=True`), each naming file, record and
    /// offset.
    #[getter]
    fn corrupt_records(&self) -> PyResult<Vec<String>> {
        self.with_progress(|p| p.corrupt_records.clone())
    }
}

fn example_dict(py: Python<'_>, example: Example) -> PyResult<Bound<'_, PyDict>> {
    let s = example.sample;
    let flat = |rows: &[[f32; 2]]| rows.as_flattened().to_vec();
    let d = PyDict::new(py);
    d.set_item("scenario_id", &s.scenario_id)?;
    d.set_item("track_id", s.track_id)?;
    d.set_item("track_index", s.track_index)?;
    d.set_item("agent_type", s.agent_type.name())?;
    d.set_item(
        "frame",
        array(py, vec![s.frame.x, s.frame.y, s.frame.heading], &[3])?,
    )?;
    let history = s.history.as_flattened().to_vec();
    d.set_item("history", array(py, history, &[HISTORY_STEPS, 5])?)?;
    d.set_item(
        "history_mask",
        array(py, s.history_mask.to_vec(), &[HISTORY_STEPS])?,
    )?;
    let neighbors = s.neighbors.as_flattened().as_flattened().to_vec();
    let neighbor_shape = [MAX_NEIGHBORS, HISTORY_STEPS, 5];
    d.set_item("neighbors", array(py, neighbors, &neighbor_shape)?)?;
    d.set_item(
        "neighbor_mask",
        array(py, s.neighbor_mask.to_vec(), &[MAX_NEIGHBORS])?,
    )?;
    let step_mask = s.neighbor_step_mask.as_flattened().to_vec();
    let step_shape = [MAX_NEIGHBORS, HISTORY_STEPS];
    d.set_item("neighbor_step_mask", array(py, step_mask, &step_shape)?)?;
    let paths = s.paths.iter().flat_map(|p| flat(p)).collect();
    d.set_item("paths", array(py, paths, &[MAX_PATHS, PATH_POINTS, 2])?)?;
    d.set_item("path_mask", array(py, s.path_mask.to_vec(), &[MAX_PATHS])?)?;
    d.set_item(
        "future",
        array(py, flat(&s.future), &[PREDICTION_POINTS, 2])?,
    )?;
    d.set_item(
        "future_mask",
        array(py, s.future_mask.to_vec(), &[PREDICTION_POINTS])?,
    )?;
    d.set_item("current_speed", s.current_speed)?;
    if !example.image.is_empty() {
        let side = RASTER_SIZE as usize;
        d.set_item("raster", array(py, example.image, &[side, side, 3])?)?;
    }
    Ok(d)
}

/// ReCoAt's examples of the agents to predict of `agent_type` in the inputs.
#[pyfunction]
#[pyo3(signature = (inputs, *, agent_type, raster = true, workers = 0, skip_corrupt = false))]
pub fn examples(
    py: Python<'_>,
    inputs: &Bound<'_, PyAny>,
    agent_type: &str,
    raster: bool,
    workers: usize,
    skip_corrupt: bool,
) -> PyResult<ExampleIterator> {
    let agent_type = AgentType::parse(agent_type)
        .filter(|t| AgentType::SCORED.contains(t))
        .ok_or_else(|| {
            PyValueError::new_err(format!(
                "agent_type {agent_type:?}: give vehicle, pedestrian or cyclist"
            ))
        })?;
    let inputs = paths(inputs)?;
    let feed = without_gil(py, || {
        let files = expand_inputs(&inputs)?;
        // The feed reads only the type, workers, read-ahead, strictness and raster pooling; the
        // batching and caching fields are the trainer's.
        let config = DataConfig {
            inputs,
            agent_type,
            batch_size: 1,
            shuffle_buffer: 0,
            chunk_scenarios: 4,
            workers,
            prefetch_batches: 0,
            strict: !skip_corrupt,
            drop_last: false,
            image_pool: raster.then_some(1),
            cache_budget_bytes: 0,
        };
        Ok(ScenarioFeed::start(files, &config))
    })?;
    Ok(ExampleIterator {
        progress: Mutex::new(Progress {
            feed,
            ready: VecDeque::new(),
            scenarios: 0,
            skipped_agents: 0,
            corrupt_records: Vec::new(),
        }),
    })
}
