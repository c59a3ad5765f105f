//! Winograd's minimal filtering F(2x2, 3x3) (Lavin and Gray, "Fast Algorithms for Convolutional
//! Neural Networks", CVPR 2016) for the 3x3 convolutions of stride 1 and padding 1, in the
//! prediction engine and in training's three passes (the input gradient is itself such a
//! convolution, of the output's gradient with the kernel turned by half a turn; the kernel's
//! gradient is [`kernel_gradient`]): each 2x2 block of output positions from its 4x4 input patch
//! with 16 products per channel pair instead of 36, so these convolutions, over a third of the
//! ResNet50's work, take 2.25 times fewer multiplications, and their input is transformed (4
//! values per input value) instead of unfolded (9 per value).
//!
//! In matrix form, for one channel pair, kernel `g` (3x3) and input patch `d` (4x4):
//! `Y = Aᵀ [(G g Gᵀ) ⊙ (Bᵀ d B)] A`. The kernel's transform `U = G g Gᵀ` is taken once, when the
//! engine is built (in training, once per call); the 16 values of the patches' transforms
//! `V = Bᵀ d B` are 16 matrices `[d_input, tiles]`, and their sum over input channels is 16
//! matrix products `M_i [d_output, tiles] = U_i [d_output, d_input] @ V_i [d_input, tiles]`,
//! run through `gemm` like the other products. Written by hand because no crate offers
//! Winograd's transforms over host buffers; checked against a direct convolution here, and
//! against Burn's outputs and gradients in the engine's and the convolution's tests.

use std::cell::RefCell;

use multiversion::multiversion;
use rayon::prelude::*;

use std::mem::MaybeUninit;

use super::product::{Destination, finish_row, multiply};
use super::unfolding::PlaneOrder;

/// Values per transformed tile: the 4x4 patch.
const TILE_VALUES: usize = 16;

/// Each thread's chunk of transformed patches or products holds at most this many values
/// (`16 * channels * tiles`, 1 MiB), so that each of its 16 products reads and writes a sixteenth
/// of that, which the core's L2 cache holds.
const CHUNK_VALUES: usize = 1 << 18;

/// Chunks per thread a convolution aims for, so that the threads finish together.
const CHUNKS_PER_THREAD: usize = 4;

/// Channel pairs per rayon task of the kernels' transforms: enough that a task outweighs its
/// scheduling (a pair is 9 values in, 16 out).
const PAIRS_PER_TASK: usize = 4096;

thread_local! {
    /// Each thread's transformed patches `[16, d_input, tiles]` and products
    /// `[16, d_output, tiles]`, kept across chunks, layers and calls.
    static CHUNK: RefCell<(Vec<f32>, Vec<f32>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

/// A 3x3 kernel (stride 1, padding 1) in Winograd's domain.
#[derive(Debug)]
pub(super) struct Winograd {
    /// `U`: `[16, d_output, d_input]`, the transform of each channel pair's kernel.
    transformed: Vec<f32>,
    d_output: usize,
    d_input: usize,
}

/// `G g Gᵀ` of a 3x3 kernel, row-major: `G = [[1, 0, 0], [½, ½, ½], [½, -½, ½], [0, 0, 1]]`.
fn kernel_transform(g: &[f32]) -> [f32; TILE_VALUES] {
    let column = |a: f32, b: f32, c: f32| [a, 0.5 * (a + b + c), 0.5 * (a - b + c), c];
    // G g: each of g's three columns through G.
    let rows: [[f32; 4]; 3] = std::array::from_fn(|x| column(g[x], g[3 + x], g[6 + x]));
    // (G g) Gᵀ: each row of G g through G.
    let mut transformed = [0.0; TILE_VALUES];
    for y in 0..4 {
        let row = column(rows[0][y], rows[1][y], rows[2][y]);
        transformed[y * 4..][..4].copy_from_slice(&row);
    }
    transformed
}

impl Winograd {
    /// The transform of `weight` `[d_output, d_input, 3, 3]`.
    pub(super) fn new(weight: &[f32], d_output: usize, d_input: usize) -> Self {
        let pairs = d_output * d_input;
        assert_eq!(weight.len(), pairs * 9, "a 3x3 kernel");
        let mut transformed = Vec::with_capacity(TILE_VALUES * pairs);
        // The tasks write disjoint runs of pairs in each of the 16 planes, which no safe split
        // expresses.
        let address = transformed.spare_capacity_mut().as_mut_ptr() as usize;
        weight
            .par_chunks(9 * PAIRS_PER_TASK)
            .enumerate()
            .for_each(|(task, kernels)| {
                let transformed = address as *mut MaybeUninit<f32>;
                for (offset, kernel) in kernels.chunks_exact(9).enumerate() {
                    let pair = task * PAIRS_PER_TASK + offset;
                    for (index, value) in kernel_transform(kernel).into_iter().enumerate() {
                        // SAFETY: `index * pairs + pair` < 16 * pairs, the capacity; each
                        // value is written by the one task that holds its pair.
                        unsafe { (*transformed.add(index * pairs + pair)).write(value) };
                    }
                }
            });
        // SAFETY: the tasks wrote the 16 transformed values of every pair.
        unsafe { transformed.set_len(TILE_VALUES * pairs) };
        Self {
            transformed,
            d_output,
            d_input,
        }
    }

    /// The transform of the kernel that takes the output's gradient of `weight`'s convolution
    /// (`weight` `[d_output, d_input, 3, 3]`) to its input's gradient: the kernel turned by half a
    /// turn, its channels swapped, `[d_input, d_output, 3, 3]`.
    pub(super) fn of_input_gradient(weight: &[f32], d_output: usize, d_input: usize) -> Self {
        assert_eq!(weight.len(), d_output * d_input * 9, "a 3x3 kernel");
        let mut turned = vec![0.0; weight.len()];
        for (pair, kernel) in weight.chunks_exact(9).enumerate() {
            let (output_channel, input_channel) = (pair / d_input, pair % d_input);
            let turned_kernel = &mut turned[(input_channel * d_output + output_channel) * 9..];
            for (value, &original) in turned_kernel[..9].iter_mut().zip(kernel.iter().rev()) {
                *value = original;
            }
        }
        Self::new(&turned, d_input, d_output)
    }

    /// Writes every value of `output` `[d_output, batch, height, width]` (planes in `order`, as
    /// the input's): the convolution of `input` `[d_input, batch, height, width]` plus `bias`,
    /// plus `residual` (of the output's shape) if any, through a ReLU if `relu`. (Dimensions
    /// named as for [`PlaneOrder::ChannelMajor`]; sample-major planes are `[batch, channels,
    /// height, width]`.)
    pub(super) fn apply(
        &self,
        input: &[f32],
        [batch, height, width]: [usize; 3],
        order: PlaneOrder,
        output: &mut [MaybeUninit<f32>],
        (bias, residual, relu): (&[f32], Option<&[f32]>, bool),
    ) {
        let positions = batch * height * width;
        assert_eq!(input.len(), self.d_input * positions, "the input's shape");
        assert_eq!(
            output.len(),
            self.d_output * positions,
            "the output's shape"
        );
        assert_eq!(bias.len(), self.d_output, "a bias per output channel");
        if let Some(residual) = residual {
            assert_eq!(
                residual.len(),
                output.len(),
                "the residual has the output's shape"
            );
        }
        let grid = TileGrid::new(order, [batch, height, width]);
        let lines = batch * grid.tile_rows;
        let lines_per_chunk = grid.lines_per_chunk(self.d_input.max(self.d_output));
        // The chunks write disjoint output lines, which no safe split of `output` expresses.
        let output_address = output.as_mut_ptr() as usize;
        (0..lines)
            .step_by(lines_per_chunk)
            .collect::<Vec<_>>()
            .into_par_iter()
            .for_each(|first| {
                let chunk = first..(first + lines_per_chunk).min(lines);
                CHUNK.with_borrow_mut(|(patches, products)| {
                    let tiles = chunk.len() * grid.tile_columns;
                    patches.resize(TILE_VALUES * self.d_input * tiles, 0.0);
                    products.resize(TILE_VALUES * self.d_output * tiles, 0.0);
                    transform_input(&grid, input, self.d_input, chunk.clone(), patches);
                    self.multiply_tiles(patches, products, tiles);
                    let output = output_address as *mut f32;
                    // SAFETY: this chunk writes only its own tile lines' output rows, inside
                    // `output`, which outlives the loop.
                    unsafe {
                        transform_output(&grid, products, chunk, output, (bias, residual, relu))
                    };
                });
            });
    }

    /// `M_i = U_i @ V_i` for the 16 values of a chunk of `tiles` tiles.
    fn multiply_tiles(&self, patches: &[f32], products: &mut [f32], tiles: usize) {
        let (d_output, d_input) = (self.d_output, self.d_input);
        for index in 0..TILE_VALUES {
            let kernel = &self.transformed[index * d_output * d_input..][..d_output * d_input];
            let patches = &patches[index * d_input * tiles..][..d_input * tiles];
            let products = &mut products[index * d_output * tiles..][..d_output * tiles];
            // SAFETY: `[d_output, tiles]`, `[d_output, d_input]` and `[d_input, tiles]`,
            // row-major, are the three slices' lengths; the destination is this thread's own.
            unsafe {
                multiply(
                    [d_output, tiles, d_input],
                    (products.as_mut_ptr(), tiles, 1),
                    (kernel.as_ptr(), d_input, 1),
                    (patches.as_ptr(), tiles, 1),
                    Destination::Overwrite,
                    gemm::Parallelism::None,
                );
            }
        }
    }
}

/// `[d_output, d_input, 3, 3]`: the kernel's gradient of a 3x3 convolution of stride 1 and padding
/// 1 of `input` `[d_input, batch, height, width]`, from its output's gradient `output_grad`
/// `[d_output, batch, height, width]` (planes in `order`, dimensions named as for
/// [`PlaneOrder::ChannelMajor`]), through F(2x2, 3x3): with `M = U ⊙ V` and `Y = Aᵀ M A`, the
/// gradient of `U` is the sum over tiles of `(A dY Aᵀ) ⊙ V`, 16 products `[d_output, tiles] @
/// [tiles, d_input]`, and the kernel's is `Gᵀ dU G`. Each thread sums its share of the tile lines
/// into a `dU` of its own.
pub(super) fn kernel_gradient(
    input: &[f32],
    output_grad: &[f32],
    [d_output, d_input]: [usize; 2],
    [batch, height, width]: [usize; 3],
    order: PlaneOrder,
) -> Vec<f32> {
    let positions = batch * height * width;
    assert_eq!(input.len(), d_input * positions, "the input's shape");
    assert_eq!(
        output_grad.len(),
        d_output * positions,
        "the gradient's shape"
    );
    let grid = TileGrid::new(order, [batch, height, width]);
    let lines = batch * grid.tile_rows;
    let lines_per_chunk = grid.lines_per_chunk(d_input.max(d_output));
    let threads = rayon::current_num_threads().min(lines).max(1);
    let pairs = d_output * d_input;
    // dU as each thread's partial sum, added up in the kernel transform's pass.
    let partial_sums: Vec<Vec<f32>> = (0..threads)
        .into_par_iter()
        .map(|thread| {
            let mut sum = vec![0.0f32; TILE_VALUES * pairs];
            let share = lines * thread / threads..lines * (thread + 1) / threads;
            CHUNK.with_borrow_mut(|(patches, gradients)| {
                for first in share.clone().step_by(lines_per_chunk) {
                    let chunk = first..(first + lines_per_chunk).min(share.end);
                    let tiles = chunk.len() * grid.tile_columns;
                    patches.resize(TILE_VALUES * d_input * tiles, 0.0);
                    gradients.resize(TILE_VALUES * d_output * tiles, 0.0);
                    transform_input(&grid, input, d_input, chunk.clone(), patches);
                    transform_gradient(&grid, output_grad, d_output, chunk, gradients);
                    for index in 0..TILE_VALUES {
                        let gradient = &gradients[index * d_output * tiles..][..d_output * tiles];
                        let patches = &patches[index * d_input * tiles..][..d_input * tiles];
                        let sum = &mut sum[index * pairs..][..pairs];
                        // SAFETY: `[d_output, d_input]`, `[d_output, tiles]` and the transpose
                        // of `[d_input, tiles]`, row-major, are the three slices' lengths; the
                        // destination is this thread's own.
                        unsafe {
                            multiply(
                                [d_output, d_input, tiles],
                                (sum.as_mut_ptr(), d_input, 1),
                                (gradient.as_ptr(), tiles, 1),
                                (patches.as_ptr(), 1, tiles),
                                Destination::Accumulate,
                                gemm::Parallelism::None,
                            );
                        }
                    }
                }
            });
            sum
        })
        .collect();
    let mut gradient = vec![0.0f32; pairs * 9];
    gradient
        .par_chunks_mut(9 * PAIRS_PER_TASK)
        .enumerate()
        .for_each(|(task, kernels)| {
            for (offset, kernel) in kernels.chunks_exact_mut(9).enumerate() {
                let pair = task * PAIRS_PER_TASK + offset;
                let values: [f32; TILE_VALUES] = std::array::from_fn(|index| {
                    partial_sums
                        .iter()
                        .map(|sum| sum[index * pairs + pair])
                        .sum()
                });
                kernel.copy_from_slice(&kernel_gradient_transform(&values));
            }
        });
    gradient
}

/// `Gᵀ dU G` of a 4x4 gradient, row-major: the transpose of [`kernel_transform`].
fn kernel_gradient_transform(u: &[f32; TILE_VALUES]) -> [f32; 9] {
    let combine =
        |a: f32, b: f32, c: f32, d: f32| [a + 0.5 * (b + c), 0.5 * (b - c), 0.5 * (b + c) + d];
    // dU G: each of dU's four rows through G's columns.
    let rows: [[f32; 3]; 4] =
        std::array::from_fn(|y| combine(u[y * 4], u[y * 4 + 1], u[y * 4 + 2], u[y * 4 + 3]));
    // Gᵀ (dU G): each column of dU G through G's columns.
    let mut gradient = [0.0; 9];
    for x in 0..3 {
        let column = combine(rows[0][x], rows[1][x], rows[2][x], rows[3][x]);
        for (y, value) in column.into_iter().enumerate() {
            gradient[y * 3 + x] = value;
        }
    }
    gradient
}

/// Writes `gradients` `[16, channels, tiles]`: `A dY Aᵀ` of each tile's 2x2 output gradient `dY`
/// (zero where the tile overhangs the map), for the tile lines `lines`, their tiles in order.
/// `A = [[1, 0], [1, 1], [1, -1], [0, -1]]`.
#[multiversion(targets("x86_64+avx2+fma"))]
fn transform_gradient(
    grid: &TileGrid,
    output_grad: &[f32],
    channels: usize,
    lines: std::ops::Range<usize>,
    gradients: &mut [f32],
) {
    let (height, width, columns) = (grid.height, grid.width, grid.tile_columns);
    let tiles = lines.len() * columns;
    // A tile line's two gradient rows, each as its tiles' left and right values.
    let mut halves = vec![0.0f32; 4 * columns];
    for channel in 0..channels {
        for (line_index, line) in lines.clone().enumerate() {
            let (sample, tile_row) = (line / grid.tile_rows, line % grid.tile_rows);
            let plane = &output_grad[grid.plane(channel, channels, sample)..][..height * width];
            for (r, sides) in halves.chunks_exact_mut(2 * columns).enumerate() {
                sides.fill(0.0);
                let y = 2 * tile_row + r;
                if y >= height {
                    continue;
                }
                let (left, right) = sides.split_at_mut(columns);
                deinterleave(&plane[y * width..][..width], left, right);
            }
            let [l0, r0, l1, r1] = four_rows(&halves);
            let first = line_index * columns;
            let run = |index: usize| {
                let start = (index * channels + channel) * tiles + first;
                start..start + columns
            };
            let rows: [&mut [f32]; TILE_VALUES] = gradients
                .get_disjoint_mut(std::array::from_fn(run))
                .expect("the transform's sixteen rows");
            for t in 0..columns {
                // dY Aᵀ: each row's two values to four; then A: the rows likewise.
                let top = [l0[t], l0[t] + r0[t], l0[t] - r0[t], -r0[t]];
                let bottom = [l1[t], l1[t] + r1[t], l1[t] - r1[t], -r1[t]];
                for c in 0..4 {
                    rows[c][t] = top[c];
                    rows[4 + c][t] = top[c] + bottom[c];
                    rows[8 + c][t] = top[c] - bottom[c];
                    rows[12 + c][t] = -bottom[c];
                }
            }
        }
    }
}

/// The 2x2 output tiles over a batch of `height x width` maps; a tile line is one sample's row of
/// tiles, `tile_columns` tiles wide.
struct TileGrid {
    order: PlaneOrder,
    batch: usize,
    height: usize,
    width: usize,
    tile_rows: usize,
    tile_columns: usize,
}

impl TileGrid {
    /// The tiles over `batch` maps of `height x width` whose planes lie in `order`.
    fn new(order: PlaneOrder, [batch, height, width]: [usize; 3]) -> Self {
        Self {
            order,
            batch,
            height,
            width,
            tile_rows: height.div_ceil(2),
            tile_columns: width.div_ceil(2),
        }
    }

    /// Tile lines per chunk for maps of at most `channels` channels: as many as
    /// [`CHUNK_VALUES`] allows, but [`CHUNKS_PER_THREAD`] chunks per thread where there are lines
    /// enough.
    fn lines_per_chunk(&self, channels: usize) -> usize {
        let lines = self.batch * self.tile_rows;
        let by_cache = CHUNK_VALUES / (TILE_VALUES * channels);
        let by_threads = lines.div_ceil(CHUNKS_PER_THREAD * rayon::current_num_threads());
        (by_cache / self.tile_columns).clamp(1, by_threads.max(1))
    }

    /// Where the plane of `channel` (of `channels`) and `sample` starts.
    fn plane(&self, channel: usize, channels: usize, sample: usize) -> usize {
        let plane = match self.order {
            PlaneOrder::ChannelMajor => channel * self.batch + sample,
            PlaneOrder::SampleMajor => sample * channels + channel,
        };
        plane * self.height * self.width
    }
}

/// Writes `patches` `[16, channels, tiles]`: `Bᵀ d B` of each tile's 4x4 input patch `d`
/// (zero outside the map), for the tile lines `lines`, their tiles in order.
/// `Bᵀ = [[1, 0, -1, 0], [0, 1, 1, 0], [0, -1, 1, 0], [0, 1, 0, -1]]`.
///
/// Tile `t`'s patch spans input columns `2t - 1` to `2t + 2`, so each input row is split into
/// its odd columns `2j - 1` (the patches' first and third) and its even ones `2j` (their
/// second and fourth): then every loop below reads and writes consecutive values.
#[multiversion(targets("x86_64+avx2+fma"))]
fn transform_input(
    grid: &TileGrid,
    input: &[f32],
    channels: usize,
    lines: std::ops::Range<usize>,
    patches: &mut [f32],
) {
    let (height, width, columns) = (grid.height, grid.width, grid.tile_columns);
    let tiles = lines.len() * columns;
    // A patch row: its odd columns, then its even ones, `columns + 1` each.
    let half = columns + 1;
    let mut rows = vec![0.0f32; 4 * 2 * half];
    let mut combined = vec![0.0f32; 4 * 2 * half];
    for channel in 0..channels {
        for (line_index, line) in lines.clone().enumerate() {
            let (sample, tile_row) = (line / grid.tile_rows, line % grid.tile_rows);
            let plane = &input[grid.plane(channel, channels, sample)..][..height * width];
            for (r, row) in rows.chunks_exact_mut(2 * half).enumerate() {
                row.fill(0.0);
                let Some(y) = (2 * tile_row + r).checked_sub(1).filter(|&y| y < height) else {
                    continue;
                };
                let (odd, even) = row.split_at_mut(half);
                // Column 2j lands at even[j], column 2j + 1 (= 2(j + 1) - 1) at odd[j + 1].
                deinterleave(&plane[y * width..][..width], even, &mut odd[1..]);
            }
            // Bᵀ d: the four rows combined, column by column.
            let [d0, d1, d2, d3] = four_rows(&rows);
            let [t0, t1, t2, t3] = four_rows_mut(&mut combined);
            for x in 0..2 * half {
                t0[x] = d0[x] - d2[x];
                t1[x] = d1[x] + d2[x];
                t2[x] = d2[x] - d1[x];
                t3[x] = d1[x] - d3[x];
            }
            // (Bᵀ d) B: each combined row's columns 2t - 1 to 2t + 2 combined, tile by tile.
            let first = line_index * columns;
            for (r, row) in combined.chunks_exact(2 * half).enumerate() {
                let (odd, even) = row.split_at(half);
                let run = |column: usize| {
                    let start = ((r * 4 + column) * channels + channel) * tiles + first;
                    start..start + columns
                };
                let [v0, v1, v2, v3] = patches
                    .get_disjoint_mut([run(0), run(1), run(2), run(3)])
                    .expect("four rows of the transform");
                // The patches' columns 2t - 1, 2t, 2t + 1 and 2t + 2, as slices of one length.
                let [p0, p1] = [&odd[..columns], &even[..columns]];
                let [p2, p3] = [&odd[1..=columns], &even[1..=columns]];
                let [v0, v1, v2, v3] = [v0, v1, v2, v3].map(|values| &mut values[..columns]);
                for t in 0..columns {
                    v0[t] = p0[t] - p2[t];
                    v1[t] = p1[t] + p2[t];
                    v2[t] = p2[t] - p1[t];
                    v3[t] = p1[t] - p3[t];
                }
            }
        }
    }
}

/// Writes the output rows of the tile lines `lines`: `Aᵀ M A` of each tile's 16 products `M`
/// (`products` `[16, channels, tiles]`) plus its channel's bias (and the residual), through
/// the ReLU if `relu`. `Aᵀ = [[1, 1, 1, 0], [0, 1, -1, -1]]`.
///
/// # Safety
/// `output` is `[channels, batch, height, width]`, channel-major, and nothing else reads or
/// writes these lines' rows meanwhile.
#[multiversion(targets("x86_64+avx2+fma"))]
unsafe fn transform_output(
    grid: &TileGrid,
    products: &[f32],
    lines: std::ops::Range<usize>,
    output: *mut f32,
    (bias, residual, relu): (&[f32], Option<&[f32]>, bool),
) {
    let (height, width, columns) = (grid.height, grid.width, grid.tile_columns);
    let tiles = lines.len() * columns;
    // The chunk's two output rows per tile line, each as its tiles' left and right values.
    let mut halves = vec![0.0f32; 4 * tiles];
    let mut row = vec![0.0f32; 2 * columns];
    for (channel, &channel_bias) in bias.iter().enumerate() {
        let m: [&[f32]; TILE_VALUES] = std::array::from_fn(|index| {
            &products[(index * bias.len() + channel) * tiles..][..tiles]
        });
        let [left_0, right_0, left_1, right_1] = four_rows_mut(&mut halves);
        for t in 0..tiles {
            // Aᵀ M: rows 0 + 1 + 2 and 1 - 2 - 3, column by column; then A.
            let top: [f32; 4] = std::array::from_fn(|c| m[c][t] + m[4 + c][t] + m[8 + c][t]);
            let bottom: [f32; 4] =
                std::array::from_fn(|c| m[4 + c][t] - m[8 + c][t] - m[12 + c][t]);
            left_0[t] = top[0] + top[1] + top[2];
            right_0[t] = top[1] - top[2] - top[3];
            left_1[t] = bottom[0] + bottom[1] + bottom[2];
            right_1[t] = bottom[1] - bottom[2] - bottom[3];
        }
        for (line_index, line) in lines.clone().enumerate() {
            let (sample, tile_row) = (line / grid.tile_rows, line % grid.tile_rows);
            for (r, sides) in halves.chunks_exact(2 * tiles).enumerate() {
                let y = 2 * tile_row + r;
                if y >= height {
                    break;
                }
                let (left, right) = sides.split_at(tiles);
                let (left, right) = (
                    &left[line_index * columns..][..columns],
                    &right[line_index * columns..][..columns],
                );
                for ((pair, &left), &right) in row.chunks_exact_mut(2).zip(left).zip(right) {
                    pair.copy_from_slice(&[left, right]);
                }
                let start = grid.plane(channel, bias.len(), sample) + y * width;
                let residual = residual.map(|values| &values[start..start + width]);
                finish_row(&mut row[..width], channel_bias, residual, relu);
                // SAFETY: row `y` of this channel's plane of `sample`, one of this chunk's
                // lines, inside `output` as the caller guarantees.
                unsafe { std::ptr::copy_nonoverlapping(row.as_ptr(), output.add(start), width) };
            }
        }
    }
}

/// Writes `values`' even-numbered values to `even` and its odd-numbered ones to `odd`, in
/// order (inlined, so that the transforms' AVX2 versions vectorise it).
#[inline(always)]
fn deinterleave(values: &[f32], even: &mut [f32], odd: &mut [f32]) {
    let pairs = values.chunks_exact(2);
    if let [last] = pairs.remainder() {
        even[values.len() / 2] = *last;
    }
    for (j, pair) in pairs.enumerate() {
        even[j] = pair[0];
        odd[j] = pair[1];
    }
}

/// The four rows of a `[4, n]` buffer.
fn four_rows(values: &[f32]) -> [&[f32]; 4] {
    let width = values.len() / 4;
    std::array::from_fn(|r| &values[r * width..][..width])
}

/// The four rows of a `[4, n]` buffer, to write.
fn four_rows_mut(values: &mut [f32]) -> [&mut [f32]; 4] {
    let width = values.len() / 4;
    let rows = std::array::from_fn(|r| r * width..(r + 1) * width);
    values.get_disjoint_mut(rows).expect("disjoint rows")
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;

    /// Where value `(channel, sample, y, x)` of maps with `channels` channels lies.
    type Layout = dyn Fn(usize, usize, usize, usize, usize) -> usize;

    /// The direct 3x3 convolution (padding 1), in f64, of `input` with `weight`
    /// `[d_output, d_input, 3, 3]`, both maps laid out as `at` says.
    fn direct(
        input: &[f32],
        weight: &[f32],
        [d_output, d_input, batch, height, width]: [usize; 5],
        at: &Layout,
    ) -> Vec<f64> {
        let mut output = vec![0.0; d_output * batch * height * width];
        for o in 0..d_output {
            for n in 0..batch {
                for y in 0..height {
                    for x in 0..width {
                        let mut sum = 0.0f64;
                        for i in 0..d_input {
                            for (k, &kernel) in
                                weight[(o * d_input + i) * 9..][..9].iter().enumerate()
                            {
                                let (iy, ix) =
                                    ((y + k / 3).wrapping_sub(1), (x + k % 3).wrapping_sub(1));
                                if iy < height && ix < width {
                                    sum += input[at(i, d_input, n, iy, ix)] as f64 * kernel as f64;
                                }
                            }
                        }
                        output[at(o, d_output, n, y, x)] = sum;
                    }
                }
            }
        }
        output
    }

    /// Deterministic values in [-1, 1).
    fn values(len: usize, seed: u64) -> Vec<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..len).map(|_| rng.random_range(-1.0..1.0)).collect()
    }

    /// F(2x2, 3x3) gives the direct convolution, plus bias, residual and ReLU, in both plane
    /// orders, on even and odd sides (tiles that overhang the map), for one sample and several,
    /// writing every output value; the input gradient's kernel is the direct convolution's
    /// transpose, `<conv(x), y> = <x, conv_transposed(y)>`; the kernel's gradient is the direct
    /// one's.
    #[test]
    fn winograd_convolution_equals_the_direct_one() {
        for [d_output, d_input, batch, height, width] in [
            [3, 2, 1, 4, 4],
            [5, 7, 2, 5, 7],
            [4, 3, 3, 1, 1],
            [8, 16, 2, 9, 6],
            // More channel pairs than a task of the kernels' transforms holds.
            [72, 64, 1, 3, 5],
        ] {
            let dims = [d_output, d_input, batch, height, width];
            let channel_major =
                move |c, _: usize, n, y, x| ((c * batch + n) * height + y) * width + x;
            let sample_major =
                move |c, channels, n, y, x| ((n * channels + c) * height + y) * width + x;
            let orders: [(PlaneOrder, &Layout); 2] = [
                (PlaneOrder::ChannelMajor, &channel_major),
                (PlaneOrder::SampleMajor, &sample_major),
            ];
            let input = values(d_input * batch * height * width, 1);
            let weight = values(d_output * d_input * 9, 2);
            let bias = values(d_output, 3);
            let residual = values(d_output * batch * height * width, 4);
            let winograd = Winograd::new(&weight, d_output, d_input);
            let zero_bias = vec![0.0; d_input];
            let transposed = Winograd::of_input_gradient(&weight, d_output, d_input);
            for (order, at) in orders {
                let direct = direct(&input, &weight, dims, at);
                let run = |kernel: &Winograd, input: &[f32], len, finish| {
                    let mut output = vec![MaybeUninit::new(f32::NAN); len];
                    kernel.apply(input, [batch, height, width], order, &mut output, finish);
                    // SAFETY: initialised above.
                    output
                        .into_iter()
                        .map(|value| unsafe { value.assume_init() })
                        .collect::<Vec<_>>()
                };
                for (with_residual, relu) in [(false, false), (true, true), (false, true)] {
                    let residual = with_residual.then_some(&residual[..]);
                    let output = run(&winograd, &input, direct.len(), (&bias, residual, relu));
                    let positions = height * width;
                    for (index, (&actual, &sum)) in output.iter().zip(&direct).enumerate() {
                        let channel = match order {
                            PlaneOrder::ChannelMajor => index / (batch * positions),
                            PlaneOrder::SampleMajor => index / positions % d_output,
                        };
                        let mut expected = sum + bias[channel] as f64;
                        expected += residual.map_or(0.0, |values| values[index] as f64);
                        if relu {
                            expected = expected.max(0.0);
                        }
                        assert!(
                            (actual as f64 - expected).abs() <= 1e-5 * (1.0 + expected.abs()),
                            "{dims:?} {order:?} residual {with_residual} relu {relu}, value \
                             {index}: {actual} against {expected}"
                        );
                    }
                }
                // The adjoint: <conv(x), y> = <x, conv_transposed(y)>.
                let gradient = values(direct.len(), 5);
                let back = run(
                    &transposed,
                    &gradient,
                    input.len(),
                    (&zero_bias, None, false),
                );
                let forward: f64 = direct
                    .iter()
                    .zip(&gradient)
                    .map(|(&a, &b)| a * b as f64)
                    .sum();
                let backward: f64 = input
                    .iter()
                    .zip(&back)
                    .map(|(&a, &b)| a as f64 * b as f64)
                    .sum();
                assert!(
                    (forward - backward).abs() <= 1e-4 * (1.0 + forward.abs()),
                    "{dims:?} {order:?}: <conv x, y> = {forward}, <x, conv_transposed y> = \
                     {backward}"
                );
                // The kernel's gradient: dW[o][i][k] = sum over samples and positions of
                // dY[o](y, x) * X[i](y + ky - 1, x + kx - 1).
                let kernel_gradient = kernel_gradient(
                    &input,
                    &gradient,
                    [d_output, d_input],
                    [batch, height, width],
                    order,
                );
                for (index, &actual) in kernel_gradient.iter().enumerate() {
                    let (o, i, k) = (index / (9 * d_input), index / 9 % d_input, index % 9);
                    let mut expected = 0.0f64;
                    for n in 0..batch {
                        for y in 0..height {
                            for x in 0..width {
                                let (iy, ix) =
                                    ((y + k / 3).wrapping_sub(1), (x + k % 3).wrapping_sub(1));
                                if iy < height && ix < width {
                                    expected += gradient[at(o, d_output, n, y, x)] as f64
                                        * input[at(i, d_input, n, iy, ix)] as f64;
                                }
                            }
                        }
                    }
                    assert!(
                        (actual as f64 - expected).abs() <= 1e-4 * (1.0 + expected.abs()),
                        "{dims:?} {order:?}: kernel gradient {index}: {actual} against {expected}"
                    );
                }
            }
        }
    }
}
