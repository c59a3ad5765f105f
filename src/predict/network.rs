//! What runs a type's network in `predict` ([`Network`]): recoat's own Burn network (the
//! native engine), or ONNX Runtime on the graph `recoat export` writes (`--engine onnxruntime`,
//! the `onnxruntime` feature), fed the same host arrays ([`InputArrays`]).

use burn::tensor::Device;

use super::engine::{Engine, EngineError, ExecutionProvider, NetworkOutput};
use crate::config::TrainConfig;
use crate::data::InputArrays;
use crate::model::FoldedReCoAt;

/// A type's network as one of the engines runs it.
pub enum Network {
    Native(FoldedReCoAt),
    #[cfg(feature = "onnxruntime")]
    OnnxRuntime(super::onnxruntime::OrtNetwork),
}

impl From<FoldedReCoAt> for Network {
    fn from(network: FoldedReCoAt) -> Self {
        Network::Native(network)
    }
}

impl Network {
    /// `network` (trained with `config`) on `engine`.
    pub fn new(
        network: FoldedReCoAt,
        config: &TrainConfig,
        engine: Engine,
        provider: ExecutionProvider,
    ) -> Result<Self, EngineError> {
        match engine {
            Engine::Native => Ok(Network::Native(network)),
            #[cfg(feature = "onnxruntime")]
            Engine::OnnxRuntime => Ok(Network::OnnxRuntime(super::onnxruntime::OrtNetwork::new(
                &network, config, provider,
            )?)),
            #[cfg(not(feature = "onnxruntime"))]
            Engine::OnnxRuntime => {
                let _ = (config, provider);
                Err(EngineError::NotBuilt)
            }
        }
    }

    /// The average-pooling factor of the rasters the network reads, `None` if it reads none.
    pub fn image_pool(&self) -> Option<usize> {
        match self {
            Network::Native(network) => network.image_pool(),
            #[cfg(feature = "onnxruntime")]
            Network::OnnxRuntime(network) => network.image_pool,
        }
    }

    /// The network's predictions for a batch; the native network runs on `device`.
    pub fn run(&self, input: InputArrays, device: &Device) -> Result<NetworkOutput, EngineError> {
        match self {
            Network::Native(network) => {
                let output = network.forward(input.to_tensors(device));
                let [_, modes, points, _] = output.trajectories.dims();
                let host = |tensor: burn::tensor::TensorData| {
                    tensor.try_to_vec::<f32>().expect("f32 outputs")
                };
                Ok(NetworkOutput {
                    modes,
                    points,
                    trajectories: host(output.trajectories.into_data()),
                    probabilities: host(output.probabilities.into_data()),
                })
            }
            #[cfg(feature = "onnxruntime")]
            Network::OnnxRuntime(network) => network.run(&input),
        }
    }
}
