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
//! run through `gemm` like the other products, shared out between the threads by chunks of
//! tiles or, where the kernels outweigh the tiles (the last stages' small maps), by index
//! ([`Sharing`]). Written by hand because no crate offers
//! Winograd's transforms over host buffers; checked against a direct convolution here, and
//! against Burn's outputs and gradients in the engine's and the convolution's tests.

use std::cell::RefCell;
use std::sync::{Mutex, PoisonError};

use multiversion::multiversion;
use rayon::prelude::*;

use std::mem::MaybeUninit;

use super::product::{Destination, finish_row, multiply};
use super::unfolding::PlaneOrder;
use kernels::{LANES, Lanes, back_transform, transform_kernels};

mod kernels;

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

impl Winograd {
    /// The transform of `weight` `[d_output, d_input, 3, 3]`.
    pub(super) fn new(weight: &[f32], d_output: usize, d_input: usize) -> Self {
        assert_eq!(weight.len(), d_output * d_input * 9, "a 3x3 kernel");
        Self::from_kernels(d_output, d_input, |pair| {
            weight[pair * 9..][..9].try_into().expect("nine values")
        })
    }

    /// The transform of the kernel that takes the output's gradient of `weight`'s convolution
    /// (`weight` `[d_output, d_input, 3, 3]`) to its input's gradient: the kernel turned by half a
    /// turn, its channels swapped, `[d_input, d_output, 3, 3]`.
    pub(super) fn of_input_gradient(weight: &[f32], d_output: usize, d_input: usize) -> Self {
        assert_eq!(weight.len(), d_output * d_input * 9, "a 3x3 kernel");
        Self::from_kernels(d_input, d_output, |pair| {
            let (input_channel, output_channel) = (pair / d_output, pair % d_output);
            let mut kernel: [f32; 9] = weight[(output_channel * d_input + input_channel) * 9..]
                [..9]
                .try_into()
                .expect("nine values");
            kernel.reverse();
            kernel
        })
    }

    /// The transform of the kernels `kernel(pair)` of the channel pairs `[d_output, d_input]`,
    /// taken in parallel, [`PAIRS_PER_TASK`] pairs per task: each task transforms its pairs
    /// [`LANES`] at a time, then copies them plane by plane, so that its writes run along the
    /// planes instead of striding across all 16.
    fn from_kernels(
        d_output: usize,
        d_input: usize,
        kernel: impl Fn(usize) -> [f32; 9] + Sync,
    ) -> Self {
        let pairs = d_output * d_input;
        let mut transformed = Vec::with_capacity(TILE_VALUES * pairs);
        // The tasks write disjoint runs of pairs in each of the 16 planes, which no safe split
        // expresses.
        let address = transformed.spare_capacity_mut().as_mut_ptr() as usize;
        (0..pairs.div_ceil(PAIRS_PER_TASK))
            .into_par_iter()
            .for_each(|task| {
                let first = task * PAIRS_PER_TASK;
                let count = PAIRS_PER_TASK.min(pairs - first);
                let kernels: Vec<[f32; 9]> = (first..first + count).map(&kernel).collect();
                let groups = transform_kernels(&kernels);
                let transformed = address as *mut f32;
                for index in 0..TILE_VALUES {
                    for (group, values) in groups.iter().enumerate() {
                        let (start, lanes) = (group * LANES, LANES.min(count - group * LANES));
                        // SAFETY: pairs `first + start..` (`lanes` of them, within this task's)
                        // of plane `index`, inside the capacity of 16 planes of `pairs` values;
                        // no other task writes them.
                        unsafe {
                            let destination = transformed.add(index * pairs + first + start);
                            match lanes {
                                LANES => destination.cast::<Lanes>().write_unaligned(values[index]),
                                _ => std::ptr::copy_nonoverlapping(
                                    values[index].0.as_ptr(),
                                    destination,
                                    lanes,
                                ),
                            }
                        }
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
        finish: (&[f32], Option<&[f32]>, bool),
    ) {
        let grid = TileGrid::new(order, [batch, height, width]);
        let sharing = Sharing::for_convolution(&grid, [self.d_output, self.d_input]);
        self.apply_shared(sharing, input, grid, output, finish);
    }

    /// [`Self::apply`], its products shared out as `sharing` says.
    fn apply_shared(
        &self,
        sharing: Sharing,
        input: &[f32],
        grid: TileGrid,
        output: &mut [MaybeUninit<f32>],
        (bias, residual, relu): (&[f32], Option<&[f32]>, bool),
    ) {
        let positions = grid.batch * grid.height * grid.width;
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
        // The chunks write disjoint output lines, which no safe split of `output` expresses.
        let output_address = output.as_mut_ptr() as usize;
        let finish = |products: &[f32], lines: std::ops::Range<usize>| {
            let output = output_address as *mut f32;
            // SAFETY: each chunk or share writes only its own tile lines' output rows, inside
            // `output`, which outlives the loops.
            unsafe { transform_output(&grid, products, lines, output, (bias, residual, relu)) };
        };
        match sharing {
            Sharing::ByTiles => {
                let lines_per_chunk = grid.lines_per_chunk(self.d_input.max(self.d_output));
                (0..grid.lines())
                    .step_by(lines_per_chunk)
                    .collect::<Vec<_>>()
                    .into_par_iter()
                    .for_each(|first| {
                        let chunk = first..(first + lines_per_chunk).min(grid.lines());
                        CHUNK.with_borrow_mut(|(patches, products)| {
                            let tiles = chunk.len() * grid.tile_columns;
                            patches.resize(TILE_VALUES * self.d_input * tiles, 0.0);
                            products.resize(TILE_VALUES * self.d_output * tiles, 0.0);
                            transform_input(&grid, input, self.d_input, chunk.clone(), patches);
                            let blocks = patches.chunks_exact(self.d_input * tiles);
                            let destinations = products.chunks_exact_mut(self.d_output * tiles);
                            for (index, (patches, products)) in blocks.zip(destinations).enumerate()
                            {
                                self.multiply_index(index, patches, products);
                            }
                            finish(products, chunk);
                        });
                    });
            }
            Sharing::ByIndex => {
                let shares = grid.shares();
                let patches: Vec<Vec<f32>> = shares
                    .par_iter()
                    .map(|share| {
                        let tiles = share.len() * grid.tile_columns;
                        let mut patches = pooled(TILE_VALUES * self.d_input * tiles);
                        transform_input(&grid, input, self.d_input, share.clone(), &mut patches);
                        patches
                    })
                    .collect();
                let mut products: Vec<Vec<f32>> = shares
                    .iter()
                    .map(|share| {
                        pooled(TILE_VALUES * self.d_output * share.len() * grid.tile_columns)
                    })
                    .collect();
                by_index(&mut products)
                    .into_par_iter()
                    .enumerate()
                    .for_each(|(index, destinations)| {
                        for (patches, products) in patches.iter().zip(destinations) {
                            self.multiply_index(index, index_block(patches, index), products);
                        }
                    });
                shares
                    .into_par_iter()
                    .zip(&products)
                    .for_each(|(share, products)| finish(products, share));
                give_back(patches.into_iter().chain(products));
            }
        }
    }

    /// `M_i = U_i @ V_i` of transform index `index`: `products` `[d_output, tiles]` from
    /// `patches` `[d_input, tiles]`, on the calling thread.
    fn multiply_index(&self, index: usize, patches: &[f32], products: &mut [f32]) {
        let (d_output, d_input) = (self.d_output, self.d_input);
        let tiles = patches.len() / d_input;
        assert_eq!(products.len(), d_output * tiles, "the products' shape");
        let kernel = &self.transformed[index * d_output * d_input..][..d_output * d_input];
        // SAFETY: `[d_output, tiles]`, `[d_output, d_input]` and `[d_input, tiles]`, row-major,
        // are the three slices' lengths; the destination is the caller's own.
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

/// How a convolution's 16 products are shared out between the threads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Sharing {
    /// Each task takes a chunk of tile lines through all 16 products, its transforms kept in
    /// the core's cache; the kernel's transform `U` is read once per chunk. For the large maps
    /// of the first stages.
    ByTiles,
    /// Each thread's share of the tile lines is transformed whole, then each task takes one of
    /// the 16 products over all the shares, reading its sixteenth of `U` once. For the last
    /// stages' small maps, where reading `U` per chunk costs more than writing and reading the
    /// whole transforms once.
    ByIndex,
}

impl Sharing {
    /// The sharing that moves fewer values for a convolution of `[d_output, d_input]` channel
    /// pairs over `grid`: by tiles, `U` once per chunk; by index, `U` once and the transforms
    /// of the input and of the products written and read once each.
    fn for_convolution(grid: &TileGrid, [d_output, d_input]: [usize; 2]) -> Self {
        let pairs = d_output * d_input;
        let by_tiles = grid.chunks(d_input.max(d_output)) * pairs;
        let by_index = 2 * (d_input + d_output) * grid.tiles() + pairs;
        Self::fewer(by_tiles, by_index)
    }

    /// The sharing that moves fewer values for the kernel gradient of such a convolution: by
    /// tiles, each thread's `dU` zeroed, read and written per chunk, and read once more to be
    /// added up; by index, the transforms of the input and of the gradient written and read
    /// once each, and `dU` written and read once.
    fn for_kernel_gradient(grid: &TileGrid, [d_output, d_input]: [usize; 2]) -> Self {
        let pairs = d_output * d_input;
        let (shares, chunks) = (grid.shares().len(), grid.chunks(d_input.max(d_output)));
        let by_tiles = (2 * shares + 2 * chunks) * pairs;
        let by_index = 2 * (d_input + d_output) * grid.tiles() + 2 * pairs;
        Self::fewer(by_tiles, by_index)
    }

    /// By index if it moves fewer values than by tiles.
    fn fewer(by_tiles: usize, by_index: usize) -> Self {
        if by_index < by_tiles {
            Self::ByIndex
        } else {
            Self::ByTiles
        }
    }
}

/// The by-index sharing's buffers, kept from call to call: a call writes every value of a buffer
/// before it reads it, so a buffer from here saves the zeroing and the page faults of a fresh
/// allocation of megabytes.
static POOL: Mutex<Vec<Vec<f32>>> = Mutex::new(Vec::new());

/// A buffer of `len` values from [`POOL`], holding whatever its last user left.
fn pooled(len: usize) -> Vec<f32> {
    let mut buffer = POOL
        .lock()
        .unwrap_or_else(PoisonError::into_inner)
        .pop()
        .unwrap_or_default();
    buffer.resize(len, 0.0);
    buffer
}

/// `buffers` back to [`POOL`].
fn give_back(buffers: impl IntoIterator<Item = Vec<f32>>) {
    POOL.lock()
        .unwrap_or_else(PoisonError::into_inner)
        .extend(buffers);
}

/// Block `index` `[rows, tiles]` of a buffer `[16, rows, tiles]`.
fn index_block(values: &[f32], index: usize) -> &[f32] {
    let block = values.len() / TILE_VALUES;
    &values[index * block..][..block]
}

/// The blocks `[rows, tiles]` of each share's buffer `[16, rows, tiles]`, gathered by index:
/// entry `i` holds block `i` of every share, so that the task of index `i` writes its products
/// into every share's buffer without touching another index's.
fn by_index(buffers: &mut [Vec<f32>]) -> Vec<Vec<&mut [f32]>> {
    let mut indices: Vec<Vec<&mut [f32]>> = (0..TILE_VALUES).map(|_| Vec::new()).collect();
    for buffer in buffers {
        let block = buffer.len() / TILE_VALUES;
        for (index, values) in buffer.chunks_exact_mut(block.max(1)).enumerate() {
            indices[index].push(values);
        }
    }
    indices
}

/// `[d_output, d_input, 3, 3]`: the kernel's gradient of a 3x3 convolution of stride 1 and padding
/// 1 of `input` `[d_input, batch, height, width]`, from its output's gradient `output_grad`
/// `[d_output, batch, height, width]` (planes in `order`, dimensions named as for
/// [`PlaneOrder::ChannelMajor`]), through F(2x2, 3x3): with `M = U ⊙ V` and `Y = Aᵀ M A`, the
/// gradient of `U` is the sum over tiles of `(A dY Aᵀ) ⊙ V`, 16 products `[d_output, tiles] @
/// [tiles, d_input]`, and the kernel's is `Gᵀ dU G`.
pub(super) fn kernel_gradient(
    input: &[f32],
    output_grad: &[f32],
    [d_output, d_input]: [usize; 2],
    [batch, height, width]: [usize; 3],
    order: PlaneOrder,
) -> Vec<f32> {
    let grid = TileGrid::new(order, [batch, height, width]);
    let sharing = Sharing::for_kernel_gradient(&grid, [d_output, d_input]);
    kernel_gradient_shared(sharing, input, output_grad, [d_output, d_input], grid)
}

/// [`kernel_gradient`], its products shared out as `sharing` says: by tiles, each thread sums
/// its share of the tile lines into a `dU` of its own, chunk by chunk; by index, each task sums
/// one of dU's 16 planes over all the tiles.
fn kernel_gradient_shared(
    sharing: Sharing,
    input: &[f32],
    output_grad: &[f32],
    [d_output, d_input]: [usize; 2],
    grid: TileGrid,
) -> Vec<f32> {
    let positions = grid.batch * grid.height * grid.width;
    assert_eq!(input.len(), d_input * positions, "the input's shape");
    assert_eq!(
        output_grad.len(),
        d_output * positions,
        "the gradient's shape"
    );
    let pairs = d_output * d_input;
    // `dU` `[16, d_output, d_input]` as one or more sums to add up.
    let sums: Vec<Vec<f32>> = match sharing {
        Sharing::ByTiles => {
            let lines_per_chunk = grid.lines_per_chunk(d_input.max(d_output));
            grid.shares()
                .into_par_iter()
                .map(|share| {
                    let mut sum = vec![0.0f32; TILE_VALUES * pairs];
                    CHUNK.with_borrow_mut(|(patches, gradients)| {
                        for first in share.clone().step_by(lines_per_chunk) {
                            let chunk = first..(first + lines_per_chunk).min(share.end);
                            let tiles = chunk.len() * grid.tile_columns;
                            patches.resize(TILE_VALUES * d_input * tiles, 0.0);
                            gradients.resize(TILE_VALUES * d_output * tiles, 0.0);
                            transform_input(&grid, input, d_input, chunk.clone(), patches);
                            transform_gradient(&grid, output_grad, d_output, chunk, gradients);
                            for (index, sum) in sum.chunks_exact_mut(pairs).enumerate() {
                                let [gradient, patches] = [&gradients[..], &patches[..]]
                                    .map(|values| index_block(values, index));
                                let mode = Destination::Accumulate;
                                add_kernel_gradient(sum, gradient, patches, d_output, mode);
                            }
                        }
                    });
                    sum
                })
                .collect()
        }
        Sharing::ByIndex => {
            let transformed: Vec<(Vec<f32>, Vec<f32>)> = grid
                .shares()
                .into_par_iter()
                .map(|share| {
                    let tiles = share.len() * grid.tile_columns;
                    let mut patches = pooled(TILE_VALUES * d_input * tiles);
                    let mut gradients = pooled(TILE_VALUES * d_output * tiles);
                    transform_input(&grid, input, d_input, share.clone(), &mut patches);
                    transform_gradient(&grid, output_grad, d_output, share, &mut gradients);
                    (patches, gradients)
                })
                .collect();
            let mut sum = pooled(TILE_VALUES * pairs);
            sum.par_chunks_mut(pairs)
                .enumerate()
                .for_each(|(index, sum)| {
                    for (share, (patches, gradients)) in transformed.iter().enumerate() {
                        let [gradient, patches] =
                            [gradients, patches].map(|values| index_block(values, index));
                        let mode = match share {
                            0 => Destination::Overwrite,
                            _ => Destination::Accumulate,
                        };
                        add_kernel_gradient(sum, gradient, patches, d_output, mode);
                    }
                });
            give_back(
                transformed
                    .into_iter()
                    .flat_map(|(patches, gradients)| [patches, gradients]),
            );
            vec![sum]
        }
    };
    let gradient = back_transform(&sums, pairs);
    if sharing == Sharing::ByIndex {
        give_back(sums);
    }
    gradient
}

/// `sum [d_output, d_input] (+)= gradient [d_output, tiles] @ patchesᵀ` (`patches` `[d_input,
/// tiles]`), on the calling thread.
fn add_kernel_gradient(
    sum: &mut [f32],
    gradient: &[f32],
    patches: &[f32],
    d_output: usize,
    mode: Destination,
) {
    let d_input = sum.len() / d_output;
    let tiles = gradient.len() / d_output;
    assert_eq!(patches.len(), d_input * tiles, "the patches' shape");
    // SAFETY: `[d_output, d_input]`, `[d_output, tiles]` and the transpose of `[d_input,
    // tiles]`, row-major, are the three slices' lengths; the destination is the caller's own.
    unsafe {
        multiply(
            [d_output, d_input, tiles],
            (sum.as_mut_ptr(), d_input, 1),
            (gradient.as_ptr(), tiles, 1),
            (patches.as_ptr(), 1, tiles),
            mode,
            gemm::Parallelism::None,
        );
    }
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

    /// The tile lines, each one sample's row of tiles.
    fn lines(&self) -> usize {
        self.batch * self.tile_rows
    }

    /// The tiles of all the lines.
    fn tiles(&self) -> usize {
        self.lines() * self.tile_columns
    }

    /// The chunks of [`Self::lines_per_chunk`] lines for maps of at most `channels` channels.
    fn chunks(&self, channels: usize) -> usize {
        self.lines().div_ceil(self.lines_per_chunk(channels))
    }

    /// The tile lines shared out between the threads: one run each, none empty (fewer runs
    /// where there are fewer lines than threads).
    fn shares(&self) -> Vec<std::ops::Range<usize>> {
        let lines = self.lines();
        let threads = rayon::current_num_threads().min(lines).max(1);
        (0..threads)
            .map(|thread| lines * thread / threads..lines * (thread + 1) / threads)
            .collect()
    }

    /// Tile lines per chunk for maps of at most `channels` channels: as many as
    /// [`CHUNK_VALUES`] allows, but [`CHUNKS_PER_THREAD`] chunks per thread where there are lines
    /// enough.
    fn lines_per_chunk(&self, channels: usize) -> usize {
        let lines = self.lines();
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
mod tests;
