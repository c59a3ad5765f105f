//! Loading torchvision's ResNet weights (e.g. ImageNet's) into the backbone, [`ResNet`]: the
//! state-dict keys remapped to this module's paths, the classifier left out.

use std::path::{Path, PathBuf};

use burn::store::{
    ApplyResult, ModuleSnapshot, PyTorchToBurnAdapter, PytorchStore, SafetensorsStore,
};

use super::backbone::ResNet;

impl ResNet {
    /// Loads the convolution and batch-norm weights of a torchvision ResNet state dict (`.pth`
    /// or `.pt` through PyTorch's pickle format, or `.safetensors`), e.g. ImageNet weights.
    ///
    /// The classifier (`fc.*`) is ignored and the output layer keeps its initialisation; every
    /// other tensor of this network must be in the file, with the same shape.
    pub fn load_torchvision_weights(&mut self, path: &Path) -> Result<(), BackboneWeightsError> {
        let read_error = |message: String| BackboneWeightsError::Read {
            path: path.to_path_buf(),
            message,
        };
        let extension = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        let result = match extension {
            "pth" | "pt" => {
                let mut store = torchvision_key_remapping()
                    .into_iter()
                    .fold(PytorchStore::from_file(path), |store, (from, to)| {
                        store.with_key_remapping(from, to)
                    })
                    .allow_partial(true);
                self.load_from(&mut store)
                    .map_err(|error| read_error(error.to_string()))?
            }
            "safetensors" => {
                let mut store = torchvision_key_remapping()
                    .into_iter()
                    .fold(SafetensorsStore::from_file(path), |store, (from, to)| {
                        store.with_key_remapping(from, to)
                    })
                    .with_from_adapter(PyTorchToBurnAdapter)
                    .allow_partial(true);
                self.load_from(&mut store)
                    .map_err(|error| read_error(error.to_string()))?
            }
            _ => return Err(BackboneWeightsError::UnsupportedFormat(path.to_path_buf())),
        };
        check_only_projection_missing(path, &result)
    }
}

/// Regexes from torchvision's state-dict keys to this module's paths.
fn torchvision_key_remapping() -> Vec<(String, String)> {
    let mut patterns = vec![
        (r"^conv1\.".to_string(), "stem.conv.".to_string()),
        (r"^bn1\.".to_string(), "stem.norm.".to_string()),
        (
            r"\.downsample\.0\.".to_string(),
            ".downsample.conv.".to_string(),
        ),
        (
            r"\.downsample\.1\.".to_string(),
            ".downsample.norm.".to_string(),
        ),
    ];
    patterns.extend((1..=4).map(|layer| {
        (
            format!(r"^layer{layer}\."),
            format!("stages.{}.blocks.", layer - 1),
        )
    }));
    patterns
}

fn check_only_projection_missing(
    path: &Path,
    result: &ApplyResult,
) -> Result<(), BackboneWeightsError> {
    let missing: Vec<String> = result
        .missing
        .iter()
        .map(|(tensor, _)| tensor.clone())
        .filter(|tensor| !tensor.starts_with("projection."))
        .collect();
    if missing.is_empty() && result.errors.is_empty() {
        Ok(())
    } else {
        Err(BackboneWeightsError::Mismatch {
            path: path.to_path_buf(),
            missing,
            errors: result.errors.iter().map(ToString::to_string).collect(),
        })
    }
}

/// Why torchvision weights could not be loaded into a [`ResNet`].
#[derive(Debug, thiserror::Error)]
pub enum BackboneWeightsError {
    /// Neither `.pth`/`.pt` nor `.safetensors`.
    #[error("backbone weights {0}: unsupported format (expected .pth, .pt or .safetensors)")]
    UnsupportedFormat(PathBuf),
    /// The file could not be read or parsed.
    #[error("cannot read backbone weights {path}: {message}")]
    Read {
        /// The weights file.
        path: PathBuf,
        /// The store's error.
        message: String,
    },
    /// The file does not fit the configured network.
    #[error(
        "backbone weights {path} do not fit the configured ResNet: missing {missing:?}, errors {errors:?}"
    )]
    Mismatch {
        /// The weights file.
        path: PathBuf,
        /// Tensors of the network the file lacks.
        missing: Vec<String>,
        /// Tensors of the wrong shape or type.
        errors: Vec<String>,
    },
}
