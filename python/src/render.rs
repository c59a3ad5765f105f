//! `recoat.render`: an agent's raster, or the picture of its predictions over it (as
//! `recoat predict --png` draws them), as an RGB numpy array.

use crate::arrays::{array, values};
use crate::errors::{Error, without_gil};
use crate::scenario::Scenario;
use pyo3::prelude::*;
use recoat::data::Example;
use recoat::features::SceneIndex;
use recoat::predict::AgentPrediction;
use recoat::predict::pictures::draw_prediction;
use recoat::raster::{RASTER_BYTES, RASTER_SIZE, Rasterizer, SceneGeometry};

/// Predictions of one agent: `trajectories` [K, T, 2] (global x, y) and `probabilities` [K].
type Modes = ((Vec<f32>, Vec<usize>), (Vec<f32>, Vec<usize>));

/// The raster of `track_id` (any track valid at the current step) as [240, 240, 3] uint8; with
/// predictions, their picture at twice the size.
#[pyfunction]
#[pyo3(signature = (scenario, track_id, *, trajectories = None, probabilities = None))]
pub fn render<'py>(
    py: Python<'py>,
    scenario: PyRef<'py, Scenario>,
    track_id: i32,
    trajectories: Option<&Bound<'py, PyAny>>,
    probabilities: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let modes: Option<Modes> = match (trajectories, probabilities) {
        (Some(t), Some(p)) => Some((
            values(t, "float32", "trajectories")?,
            values(p, "float32", "probabilities")?,
        )),
        (None, None) => None,
        _ => {
            let message = "give trajectories and probabilities together";
            return Err(Error::Argument(message.into()).into());
        }
    };
    let inner = scenario.inner.clone();
    let (rgb, side) = without_gil(py, move || {
        let scenario = &*inner;
        let no_track = || Error::Argument(format!("scenario {}: no track {track_id}", scenario.id));
        let index = scenario
            .tracks
            .iter()
            .position(|t| t.id == track_id)
            .ok_or_else(no_track)?;
        let sample = SceneIndex::new(scenario).sample(index).map_err(|reason| {
            Error::Argument(format!(
                "scenario {}: track {track_id} has no raster: {reason}",
                scenario.id
            ))
        })?;
        let mut image = vec![0u8; RASTER_BYTES];
        Rasterizer::new()
            .render(&SceneGeometry::new(scenario), &sample, &mut image)
            .map_err(Error::other)?;
        let Some(((points, shape), (probabilities, p_shape))) = modes else {
            return Ok((image, RASTER_SIZE));
        };
        let &[k, t, 2] = &shape[..] else {
            return Err(Error::Argument(format!(
                "trajectories: shape {shape:?}, expected [K, T, 2]"
            )));
        };
        if p_shape[..] != [k] {
            return Err(Error::Argument(format!(
                "probabilities: shape {p_shape:?}, expected [{k}]"
            )));
        }
        let prediction = AgentPrediction {
            scenario_id: scenario.id.clone(),
            track_id,
            agent_type: sample.agent_type,
            trajectories: points
                .chunks_exact(2 * t)
                .map(|mode| mode.chunks_exact(2).map(|p| [p[0], p[1]]).collect())
                .collect(),
            probabilities,
        };
        let picture =
            draw_prediction(&Example { sample, image }, &prediction).map_err(Error::other)?;
        // Pictures are opaque, so the premultiplied colour is the colour.
        let rgb = picture
            .data()
            .chunks_exact(4)
            .flat_map(|rgba| [rgba[0], rgba[1], rgba[2]])
            .collect();
        Ok((rgb, picture.width()))
    })?;
    let side = side as usize;
    array(py, rgb, &[side, side, 3])
}
