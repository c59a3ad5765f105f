//! The inference engines' vocabulary: which engine `predict` runs the models with, where ONNX
//! Runtime runs, what goes wrong, and what a network returns for a batch (host arrays). The
//! engines themselves are [`super::network::Network`]'s variants.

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
