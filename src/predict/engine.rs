//! What runs a type's network in `predict` ([`Network`]): recoat's own Burn network (the
//! native engine), or ONNX Runtime on the graph `recoat export` writes (`--engine onnxruntime`,
//! the `onnxruntime` feature), fed the same host arrays ([`InputArrays`]).

use burn::tensor::Device;

use crate::config::TrainConfig;
use crate::data::InputArrays;
use crate::model::FoldedReCoAt;

/// The inference engine `predict` runs the models with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum Engine {
    /// recoat's own network (Burn), on `--device`.
    #[default]
    Native,
    /// ONNX Runtime on the exported graph (its library loaded from `ORT_DYLIB_PATH`, else the
    /// system's `libonnxruntime.so`), with `--execution-provider`.
    #[value(name = "onnxruntime")]
    OnnxRuntime,
}

/// Where ONNX Runtime runs the graph.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum ExecutionProvider {
    /// ONNX Runtime's CPU kernels.
    #[default]
    Cpu,
    /// NVIDIA GPUs through CUDA (needs onnxruntime-gpu's library and CUDA 12's).
    Cuda,
    /// NVIDIA GPUs through TensorRT (needs onnxruntime-gpu's library and TensorRT's).
    #[value(name = "tensorrt")]
    TensorRt,
}

#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    #[error(
        "this recoat was built without the `onnxruntime` feature: `cargo install --path . --features onnxruntime`"
    )]
    NotBuilt,
    #[error(
        "ONNX Runtime could not be loaded: {0}; `pip install onnxruntime` and set ORT_DYLIB_PATH to the libonnxruntime.so.* in its onnxruntime/capi/ folder (docs/deploy.md)"
    )]
    Library(String),
    #[error("ONNX Runtime")]
    Runtime(#[source] Box<dyn std::error::Error + Send + Sync>),
}

/// The host arrays a network returns for a batch.
pub struct NetworkOutput {
    pub modes: usize,
    pub points: usize,
    /// `[batch, modes, points, 2]`, agent frame, row-major.
    pub trajectories: Vec<f32>,
    /// `[batch, modes]`.
    pub probabilities: Vec<f32>,
}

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
