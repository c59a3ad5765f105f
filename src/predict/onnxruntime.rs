//! ONNX Runtime as `predict`'s engine: the network exported in memory ([`crate::export`]) and
//! run by an ONNX Runtime session, whose library is loaded at run time (the `ort` crate's
//! `load-dynamic`): `ORT_DYLIB_PATH`, else the system's `libonnxruntime.so`.

use std::sync::{Mutex, OnceLock};

use ort::environment::Environment;
use ort::ep;
use ort::session::Session;
use ort::value::TensorRef;

use super::engine::{EngineError, ExecutionProvider, NetworkOutput};
use crate::config::TrainConfig;
use crate::data::InputArrays;
use crate::model::FoldedReCoAt;
use crate::onnx::encode;

/// A session on one type's exported network.
pub struct OrtNetwork {
    /// `Session::run` takes `&mut`; batches of one type run one at a time anyway.
    session: Mutex<Session>,
    /// The graph's inputs, those of [`crate::model::INPUT_NAMES`] the network reads.
    inputs: Vec<String>,
    pub(super) image_pool: Option<usize>,
}

/// ONNX Runtime's environment, its library loaded once per process; later calls return the
/// first outcome.
fn environment() -> Result<&'static Environment, EngineError> {
    static ENVIRONMENT: OnceLock<Result<Environment, String>> = OnceLock::new();
    ENVIRONMENT
        .get_or_init(|| {
            let path = std::env::var("ORT_DYLIB_PATH")
                .ok()
                .filter(|p| !p.is_empty())
                .unwrap_or_else(|| {
                    format!(
                        "{}onnxruntime{}",
                        std::env::consts::DLL_PREFIX,
                        std::env::consts::DLL_SUFFIX
                    )
                });
            ort::init_from(&path)
                .map_err(|e| e.to_string())?
                .with_name("recoat")
                .build()
                .map_err(|e| format!("{path}: {e}"))
        })
        .as_ref()
        .map_err(|message| EngineError::Library(message.clone()))
}

fn runtime(error: impl Into<ort::Error>) -> EngineError {
    EngineError::Runtime(Box::new(error.into()))
}

impl OrtNetwork {
    /// A session on `network`'s graph (trained with `config`), on `provider`. A provider that
    /// cannot be registered (a CPU-only library, no GPU) is an error, not a quiet fallback.
    pub fn new(
        network: &FoldedReCoAt,
        config: &TrainConfig,
        provider: ExecutionProvider,
    ) -> Result<Self, EngineError> {
        let environment = environment()?;
        // Uncalibrated: the predictor applies a run's temperature to every engine's output.
        let bytes = encode(&crate::export::onnx_model(network, config, None));
        let providers = match provider {
            ExecutionProvider::Cpu => vec![],
            ExecutionProvider::Cuda => vec![ep::CUDA::default().build().error_on_failure()],
            ExecutionProvider::TensorRt => {
                vec![ep::TensorRT::default().build().error_on_failure()]
            }
        };
        let session = Session::builder(environment)
            .map_err(runtime)?
            .with_execution_providers(providers)
            .map_err(runtime)?
            .commit_from_memory(&bytes)
            .map_err(runtime)?;
        let inputs = session
            .inputs()
            .iter()
            .map(|input| input.name().to_string())
            .collect();
        Ok(OrtNetwork {
            session: Mutex::new(session),
            inputs,
            image_pool: network.image_pool(),
        })
    }

    /// See [`super::network::Network::run`].
    pub fn run(&self, input: &InputArrays) -> Result<NetworkOutput, EngineError> {
        let mut values = Vec::with_capacity(self.inputs.len());
        for name in &self.inputs {
            let (dims, data) = input.named(name).expect("the graph's inputs are recoat's");
            let tensor = TensorRef::from_array_view((dims.to_vec(), data)).map_err(runtime)?;
            values.push((name.as_str(), tensor));
        }
        let mut session = self
            .session
            .lock()
            .expect("no run panicked holding the session");
        let outputs = session.run(values).map_err(runtime)?;
        let read = |name: &str| -> Result<(Vec<i64>, Vec<f32>), EngineError> {
            let (shape, data) = outputs[name].try_extract_tensor::<f32>().map_err(runtime)?;
            Ok((shape.to_vec(), data.to_vec()))
        };
        let (shape, trajectories) = read("trajectories")?;
        let (_, probabilities) = read("probabilities")?;
        Ok(NetworkOutput {
            modes: shape[1] as usize,
            points: shape[2] as usize,
            trajectories,
            probabilities,
        })
    }
}
