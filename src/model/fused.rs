//! The folded backbone's forward on flex, as prediction runs it: each convolution one pass over
//! host buffers, its bias, the residual and the ReLU applied to each tile of its output as soon
//! as the tile's matrix product has written it, while the tile is still in the cache.
//!
//! Burn's operations run a folded block as ten passes over memory (three convolutions, three
//! bias adds, the residual add, three ReLUs), each output a fresh zeroed allocation, and the
//! 1x1 convolutions as a batched matrix product per sample; the last stages' products are then
//! only 64 positions wide, so the kernel is packed anew for every 64 positions
//! (docs/benchmarks.md, "The native engine"). Here the feature maps are kept channel-major
//! (`[channels, batch, height, width]`, [`PlaneOrder::ChannelMajor`]): a 1x1 convolution of the
//! whole batch is then one product, `weight [d_output, d_input] @ maps [d_input, batch *
//! positions]`, split into tiles of output columns across the threads, and a k x k one the same
//! product over its unfolded input, unfolded tile by tile (a 3x3 one of stride 1 and padding 1
//! goes through Winograd's transform instead, [`super::winograd`]). The stem reads Burn's
//! sample-major images and writes channel-major maps; the head's pooling reads them back per
//! sample. Buffers are reused across layers and calls ([`Buffers`]), so no page is faulted in or
//! zeroed twice. Written by hand because no crate runs a network on Burn's weights this way;
//! checked against the Burn path of [`super::FoldedResNet`] in the tests.

use std::cell::RefCell;
use std::mem::MaybeUninit;
use std::sync::Mutex;

use burn::nn::PaddingConfig2d;
use burn::nn::conv::Conv2d;
use burn::nn::pool::MaxPool2d;
use burn::prelude::*;
use burn::tensor::TensorData;
use rayon::prelude::*;

use super::product::{Destination, finish_row, multiply};
use super::unfolding::{ConvWindow, PlaneOrder, Unfolding};
use super::winograd::Winograd;

/// Output positions per tile at least (whole output lines): wide enough that packing the
/// kernel for each tile's product is small beside the product.
const MIN_POSITIONS_PER_TILE: usize = 256;

/// Output positions per tile at most: the unfolded tile of the widest kernel (4,608 rows in the
/// ResNet50's last stage) stays within 10 MiB.
const MAX_POSITIONS_PER_TILE: usize = 512;

/// Tiles per thread a convolution aims for, so that the threads finish together.
const TILES_PER_THREAD: usize = 4;

/// The folded ResNet's layers before its dense layer, with host copies of their weights.
#[derive(Debug)]
pub(super) struct FusedResNet {
    stem: FusedConv,
    max_pool: Option<Pool>,
    blocks: Vec<FusedBlock>,
    flatten: bool,
    buffers: Buffers,
}

/// A block's convolutions in turn (a ReLU after each), the last one's output plus the
/// shortcut's (or the block's input).
#[derive(Debug)]
struct FusedBlock {
    units: Vec<FusedConv>,
    shortcut: Option<FusedConv>,
}

/// A convolution with a bias.
#[derive(Debug)]
struct FusedConv {
    kernel: Kernel,
    /// The order of its input's planes.
    reads: PlaneOrder,
    bias: Vec<f32>,
    d_output: usize,
    window: ConvWindow,
}

/// How a convolution's products are taken.
#[derive(Debug)]
enum Kernel {
    /// Over the unfolded input: the weight `[d_output, d_input * kernel positions]`.
    Unfolded(Vec<f32>),
    /// Winograd's F(2x2, 3x3), for 3x3 kernels of stride 1 and padding 1.
    Winograd(Winograd),
}

/// A max-pool's window.
#[derive(Debug)]
struct Pool {
    window: ConvWindow,
}

/// A batch of feature maps `[channels, batch, height, width]` (channel-major), or the input
/// images `[batch, channels, height, width]`.
struct Maps {
    values: Vec<f32>,
    dims: [usize; 4],
}

/// Buffers of finished feature maps, handed out again: a layer's output reuses memory that a
/// previous layer (or call) already faulted in.
#[derive(Debug, Default)]
struct Buffers(Mutex<Vec<Vec<f32>>>);

thread_local! {
    /// Each thread's unfolded tile, kept across tiles, layers and calls.
    static COLUMNS: RefCell<Vec<f32>> = const { RefCell::new(Vec::new()) };
}

/// The window of a padding configuration that is explicit (or valid); `None` for Burn's
/// "same", which this engine leaves to Burn.
fn window(
    kernel: [usize; 2],
    stride: [usize; 2],
    padding: &PaddingConfig2d,
    dilation: [usize; 2],
) -> Option<ConvWindow> {
    let padding = match *padding {
        PaddingConfig2d::Valid => [[0, 0], [0, 0]],
        PaddingConfig2d::Explicit(top, left, bottom, right) => [[top, left], [bottom, right]],
        PaddingConfig2d::Same => return None,
    };
    Some(ConvWindow {
        kernel,
        stride,
        padding,
        dilation,
    })
}

/// A tensor's values as f32.
fn host_values<const D: usize>(tensor: Tensor<D>) -> Vec<f32> {
    tensor
        .into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .expect("converted to f32")
}

impl FusedConv {
    /// The convolution `conv` of input planes in order `reads`; `None` for what this engine
    /// leaves to Burn: grouped convolutions, "same" padding.
    fn new(conv: &Conv2d, reads: PlaneOrder) -> Option<Self> {
        if conv.groups != 1 {
            return None;
        }
        let [d_output, d_input, kernel_height, kernel_width] = conv.weight.dims();
        let window = window(
            [kernel_height, kernel_width],
            conv.stride,
            &conv.padding,
            conv.dilation,
        )?;
        let bias = match &conv.bias {
            Some(bias) => host_values(bias.val()),
            None => vec![0.0; d_output],
        };
        let weight = host_values(conv.weight.val());
        // The Winograd kernel reads and writes planes in one order; the stem reads sample-major
        // images and writes channel-major maps.
        let kernel = match window == ConvWindow::SAME_SIZE_3X3 && reads == PlaneOrder::ChannelMajor
        {
            true => Kernel::Winograd(Winograd::new(&weight, d_output, d_input)),
            false => Kernel::Unfolded(weight),
        };
        Some(Self {
            kernel,
            reads,
            bias,
            d_output,
            window,
        })
    }

    /// `[d_output, batch, out_height, out_width]`: the convolution of `input` plus its bias,
    /// plus `residual` (of the output's shape) if any, through a ReLU if `relu`.
    fn apply(&self, input: &Maps, residual: Option<&Maps>, relu: bool, buffers: &Buffers) -> Maps {
        let order = self.reads;
        let [batch, d_input, height, width] = match order {
            PlaneOrder::SampleMajor => input.dims,
            PlaneOrder::ChannelMajor => {
                let [channels, batch, height, width] = input.dims;
                [batch, channels, height, width]
            }
        };
        let unfolding = Unfolding::new(
            [batch, d_input, height, width],
            self.d_output,
            self.window,
            order,
        )
        .expect("a non-empty batch and output");
        let [out_height, out_width] = unfolding.out;
        let (rows, columns) = (unfolding.rows(), batch * unfolding.positions());
        let dims = [self.d_output, batch, out_height, out_width];
        if let Some(residual) = residual {
            assert_eq!(residual.dims, dims, "the residual has the output's shape");
        }
        let mut output = buffers.take(self.d_output * columns);
        let weight = match &self.kernel {
            Kernel::Winograd(winograd) => {
                let residual = residual.map(|maps| &maps.values[..]);
                let finish = (&self.bias[..], residual, relu);
                // SAFETY: `f32` and `MaybeUninit<f32>` share their layout, and the kernel writes
                // only `f32`s.
                let slots = unsafe {
                    &mut *(output.as_mut_slice() as *mut [f32] as *mut [MaybeUninit<f32>])
                };
                let shape = [batch, height, width];
                winograd.apply(
                    &input.values,
                    shape,
                    PlaneOrder::ChannelMajor,
                    slots,
                    finish,
                );
                return Maps {
                    values: output,
                    dims,
                };
            }
            Kernel::Unfolded(weight) => weight,
        };
        // The tiles write disjoint columns of the same rows, which no safe split expresses.
        let output_address = output.as_mut_ptr() as usize;
        let lines = tiles(batch * out_height, out_width);
        lines.into_par_iter().for_each(|lines| {
            let (first, tile_width) = (lines.start * out_width, lines.len() * out_width);
            COLUMNS.with_borrow_mut(|unfolded| {
                let (rhs, rhs_row) = unfolding.unfolded(&input.values, lines.clone(), unfolded);
                let destination = (output_address as *mut f32).wrapping_add(first);
                // SAFETY: the destination is the `d_output` rows of `tile_width` values from
                // `first`, `columns` apart: inside `output`, which outlives the loop, and
                // written by this tile alone. The kernel is `[d_output, rows]` row-major; the
                // right operand is `rows` rows of `tile_width` values `rhs_row` apart, inside
                // the input (its channels' planes from column `first`) or the unfolded tile.
                unsafe {
                    multiply(
                        [self.d_output, tile_width, rows],
                        (destination, columns, 1),
                        (weight.as_ptr(), rows, 1),
                        (rhs.as_ptr(), rhs_row, 1),
                        Destination::Overwrite,
                        gemm::Parallelism::None,
                    );
                }
                for (channel, &bias) in self.bias.iter().enumerate() {
                    let start = channel * columns + first;
                    // SAFETY: the tile's row `channel`, written above, inside `output` and
                    // touched by this tile alone.
                    let values = unsafe {
                        std::slice::from_raw_parts_mut(
                            destination.add(channel * columns),
                            tile_width,
                        )
                    };
                    let residual = residual.map(|maps| &maps.values[start..start + tile_width]);
                    finish_row(values, bias, residual, relu);
                }
            });
        });
        Maps {
            values: output,
            dims,
        }
    }
}

/// The output lines (sample and output row) in tiles of whole lines, each of
/// [`MIN_POSITIONS_PER_TILE`] to [`MAX_POSITIONS_PER_TILE`] positions where the lines allow,
/// about [`TILES_PER_THREAD`] per thread.
fn tiles(lines: usize, line_width: usize) -> Vec<std::ops::Range<usize>> {
    let positions = lines * line_width;
    let per_tile = (positions / (TILES_PER_THREAD * rayon::current_num_threads()))
        .clamp(MIN_POSITIONS_PER_TILE, MAX_POSITIONS_PER_TILE);
    let lines_per_tile = per_tile.div_ceil(line_width).clamp(1, lines);
    (0..lines)
        .step_by(lines_per_tile)
        .map(|first| first..(first + lines_per_tile).min(lines))
        .collect()
}

impl Pool {
    /// `None` for "same" padding or a ceiling mode, which this engine leaves to Burn.
    fn new(pool: &MaxPool2d) -> Option<Self> {
        let window = window(pool.kernel_size, pool.stride, &pool.padding, pool.dilation)?;
        (!pool.ceil_mode).then_some(Self { window })
    }

    /// `[channels, batch, out_height, out_width]`: the largest value in each window of `input`
    /// (the padding never chosen), plane by plane.
    fn apply(&self, input: &Maps, buffers: &Buffers) -> Maps {
        let [channels, batch, height, width] = input.dims;
        let ConvWindow {
            kernel,
            stride,
            padding: [padding, _],
            dilation,
        } = self.window;
        let unfolding = Unfolding::new(
            [batch, channels, height, width],
            channels,
            self.window,
            PlaneOrder::ChannelMajor,
        )
        .expect("a non-empty batch and output");
        let [out_height, out_width] = unfolding.out;
        let mut output = buffers.take(channels * batch * out_height * out_width);
        let inputs = input.values.par_chunks(height * width);
        let outputs = output.par_chunks_mut(out_height * out_width);
        inputs.zip(outputs).for_each(|(plane, pooled)| {
            for (oy, pooled_row) in pooled.chunks_mut(out_width).enumerate() {
                for (ox, value) in pooled_row.iter_mut().enumerate() {
                    let mut largest = f32::NEG_INFINITY;
                    for ky in 0..kernel[0] {
                        let iy = (oy * stride[0] + ky * dilation[0]).checked_sub(padding[0]);
                        let Some(iy) = iy.filter(|&iy| iy < height) else {
                            continue;
                        };
                        for kx in 0..kernel[1] {
                            let ix = (ox * stride[1] + kx * dilation[1]).checked_sub(padding[1]);
                            if let Some(ix) = ix.filter(|&ix| ix < width) {
                                largest = largest.max(plane[iy * width + ix]);
                            }
                        }
                    }
                    *value = largest;
                }
            }
        });
        Maps {
            values: output,
            dims: [channels, batch, out_height, out_width],
        }
    }
}

impl Buffers {
    /// A buffer of `len` values, whatever they are: the smallest kept one that holds them, else
    /// a new one.
    fn take(&self, len: usize) -> Vec<f32> {
        let mut kept = self.0.lock().expect("no thread panicked with the buffers");
        let fitting = (0..kept.len())
            .filter(|&index| kept[index].capacity() >= len)
            .min_by_key(|&index| kept[index].capacity());
        let mut buffer = fitting.map_or_else(Vec::new, |index| kept.swap_remove(index));
        drop(kept);
        // Zeroes only values the buffer never held.
        buffer.resize(len, 0.0);
        buffer
    }

    /// Keeps `maps`' buffer for a later layer.
    fn give(&self, maps: Maps) {
        let mut kept = self.0.lock().expect("no thread panicked with the buffers");
        kept.push(maps.values);
    }
}

impl FusedResNet {
    /// The engine of a folded ResNet's layers; `None` if one of them is of a kind it leaves to
    /// Burn.
    pub(super) fn new<'a>(
        stem: &Conv2d,
        max_pool: Option<&MaxPool2d>,
        blocks: impl IntoIterator<Item = (&'a [Conv2d], Option<&'a Conv2d>)>,
        flatten: bool,
    ) -> Option<Self> {
        let blocks = blocks
            .into_iter()
            .map(|(units, shortcut)| {
                let conv = |conv| FusedConv::new(conv, PlaneOrder::ChannelMajor);
                Some(FusedBlock {
                    units: units.iter().map(conv).collect::<Option<_>>()?,
                    shortcut: shortcut.map_or(Some(None), |shortcut| conv(shortcut).map(Some))?,
                })
            })
            .collect::<Option<_>>()?;
        let max_pool = max_pool.map_or(Some(None), |pool| Pool::new(pool).map(Some))?;
        Some(Self {
            stem: FusedConv::new(stem, PlaneOrder::SampleMajor)?,
            max_pool,
            blocks,
            flatten,
            buffers: Buffers::default(),
        })
    }

    /// The pooled (or flattened) last feature map, on the images' device.
    ///
    /// # Shapes
    /// - `images`: `[batch, 3, height, width]`
    /// - output: `[batch, channels]` (pooled) or `[batch, channels * positions]` (flattened)
    pub(super) fn forward(&self, images: Tensor<4>) -> Tensor<2> {
        let device = images.device();
        let images = Maps {
            dims: images.dims(),
            values: host_values(images),
        };
        let buffers = &self.buffers;
        let mut x = self.stem.apply(&images, None, true, buffers);
        if let Some(pool) = &self.max_pool {
            let pooled = pool.apply(&x, buffers);
            buffers.give(std::mem::replace(&mut x, pooled));
        }
        for block in &self.blocks {
            let shortcut = block
                .shortcut
                .as_ref()
                .map(|conv| conv.apply(&x, None, false, buffers));
            let (last, inner) = block.units.split_last().expect("a block has convolutions");
            let mut y: Option<Maps> = None;
            for conv in inner {
                let next = conv.apply(y.as_ref().unwrap_or(&x), None, true, buffers);
                if let Some(used) = y.replace(next) {
                    buffers.give(used);
                }
            }
            let residual = shortcut.as_ref().unwrap_or(&x);
            let output = last.apply(y.as_ref().unwrap_or(&x), Some(residual), true, buffers);
            for used in [y, shortcut, Some(std::mem::replace(&mut x, output))] {
                used.into_iter().for_each(|maps| buffers.give(maps));
            }
        }
        let features = self.head(&x);
        buffers.give(x);
        Tensor::from_data(features, &device)
    }

    /// `[batch, channels]`: each plane's mean, or `[batch, channels * positions]`: every value,
    /// sample by sample.
    fn head(&self, maps: &Maps) -> TensorData {
        let [channels, batch, height, width] = maps.dims;
        let positions = height * width;
        let planes = maps.values.chunks(positions);
        if self.flatten {
            let mut features = vec![0.0f32; batch * channels * positions];
            for (plane_index, plane) in planes.enumerate() {
                let (channel, sample) = (plane_index / batch, plane_index % batch);
                features[(sample * channels + channel) * positions..][..positions]
                    .copy_from_slice(plane);
            }
            return TensorData::new(features, [batch, channels * positions]);
        }
        let mut features = vec![0.0f32; batch * channels];
        for (plane_index, plane) in planes.enumerate() {
            let (channel, sample) = (plane_index / batch, plane_index % batch);
            let sum: f64 = plane.iter().map(|&value| value as f64).sum();
            features[sample * channels + channel] = (sum / positions as f64) as f32;
        }
        TensorData::new(features, [batch, channels])
    }
}
