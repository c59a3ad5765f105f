//! The kernels' side of Winograd's F(2x2, 3x3): the transform `G g Gᵀ` of every channel pair's
//! 3x3 kernel and the kernel gradient's transform back, `Gᵀ dU G`, [`LANES`] pairs at a time.

use multiversion::multiversion;
use rayon::prelude::*;

use super::{PAIRS_PER_TASK, TILE_VALUES};

/// Kernels transformed side by side, one per lane of [`Lanes`].
pub(super) const LANES: usize = 8;

/// One value of [`LANES`] kernels side by side: the kernels' transforms are written once, over
/// these, and the compiler turns each operation into one vector operation (with AVX2 where the
/// CPU has it) instead of eight.
#[derive(Clone, Copy, Default)]
#[repr(transparent)]
pub(super) struct Lanes(pub(super) [f32; LANES]);

impl std::ops::Add for Lanes {
    type Output = Self;
    #[inline(always)]
    fn add(self, other: Self) -> Self {
        Self(std::array::from_fn(|lane| self.0[lane] + other.0[lane]))
    }
}

impl std::ops::Sub for Lanes {
    type Output = Self;
    #[inline(always)]
    fn sub(self, other: Self) -> Self {
        Self(std::array::from_fn(|lane| self.0[lane] - other.0[lane]))
    }
}

impl std::ops::Mul<f32> for Lanes {
    type Output = Self;
    #[inline(always)]
    fn mul(self, factor: f32) -> Self {
        Self(self.0.map(|value| value * factor))
    }
}

/// `G g Gᵀ` of 3x3 kernels, row-major: `G = [[1, 0, 0], [½, ½, ½], [½, -½, ½], [0, 0, 1]]`.
#[inline(always)]
fn kernel_transform(g: &[Lanes; 9]) -> [Lanes; TILE_VALUES] {
    let column = |a: Lanes, b: Lanes, c: Lanes| [a, (a + b + c) * 0.5, (a - b + c) * 0.5, c];
    // G g: each of g's three columns through G.
    let rows: [[Lanes; 4]; 3] = std::array::from_fn(|x| column(g[x], g[3 + x], g[6 + x]));
    // (G g) Gᵀ: each row of G g through G.
    let mut transformed = [Lanes::default(); TILE_VALUES];
    for y in 0..4 {
        let row = column(rows[0][y], rows[1][y], rows[2][y]);
        transformed[y * 4..][..4].copy_from_slice(&row);
    }
    transformed
}

/// [`kernel_transform`] of `kernels`, [`LANES`] at a time: entry `g` holds the transforms of
/// kernels `g * LANES` on (zero past the last kernel).
#[multiversion(targets("x86_64+avx2+fma"))]
pub(super) fn transform_kernels(kernels: &[[f32; 9]]) -> Vec<[Lanes; TILE_VALUES]> {
    kernels
        .chunks(LANES)
        .map(|group| {
            let g = std::array::from_fn(|k| {
                Lanes(std::array::from_fn(|lane| {
                    group.get(lane).map_or(0.0, |kernel| kernel[k])
                }))
            });
            kernel_transform(&g)
        })
        .collect()
}

/// `[pairs, 3, 3]`: `Gᵀ dU G` of the sum of `sums` (each `dU` `[16, pairs]`), in parallel,
/// [`PAIRS_PER_TASK`] pairs per task: each task adds up its pairs' runs of the 16 planes into a
/// block of its own, reading along the planes, then transforms the block's pairs.
pub(super) fn back_transform(sums: &[Vec<f32>], pairs: usize) -> Vec<f32> {
    let mut gradient = vec![0.0f32; pairs * 9];
    gradient
        .par_chunks_mut(9 * PAIRS_PER_TASK)
        .enumerate()
        .for_each(|(task, kernels)| {
            let (first, count) = (task * PAIRS_PER_TASK, kernels.len() / 9);
            let mut block = vec![0.0f32; TILE_VALUES * count];
            for (index, row) in block.chunks_exact_mut(count).enumerate() {
                for sum in sums {
                    let values = &sum[index * pairs + first..][..count];
                    row.iter_mut()
                        .zip(values)
                        .for_each(|(row, &value)| *row += value);
                }
            }
            back_transform_block(&block, kernels);
        });
    gradient
}

/// `Gᵀ dU G` of 4x4 gradients, row-major: the transpose of [`kernel_transform`].
#[inline(always)]
fn kernel_gradient_transform(u: &[Lanes; TILE_VALUES]) -> [Lanes; 9] {
    let combine = |a: Lanes, b: Lanes, c: Lanes, d: Lanes| {
        [a + (b + c) * 0.5, (b - c) * 0.5, (b + c) * 0.5 + d]
    };
    // dU G: each of dU's four rows through G's columns.
    let rows: [[Lanes; 3]; 4] =
        std::array::from_fn(|y| combine(u[y * 4], u[y * 4 + 1], u[y * 4 + 2], u[y * 4 + 3]));
    // Gᵀ (dU G): each column of dU G through G's columns.
    let mut gradient = [Lanes::default(); 9];
    for x in 0..3 {
        let column = combine(rows[0][x], rows[1][x], rows[2][x], rows[3][x]);
        for (y, value) in column.into_iter().enumerate() {
            gradient[y * 3 + x] = value;
        }
    }
    gradient
}

/// `kernels` `[pairs, 3, 3]`: [`kernel_gradient_transform`] of the pairs of `block` `[16,
/// pairs]`, [`LANES`] pairs at a time.
#[multiversion(targets("x86_64+avx2+fma"))]
fn back_transform_block(block: &[f32], kernels: &mut [f32]) {
    let count = kernels.len() / 9;
    for (group, kernels) in kernels.chunks_mut(9 * LANES).enumerate() {
        let start = group * LANES;
        let u = std::array::from_fn(|index| {
            let values = &block[index * count + start..][..kernels.len() / 9];
            Lanes(std::array::from_fn(|lane| {
                values.get(lane).copied().unwrap_or(0.0)
            }))
        });
        let gradient = kernel_gradient_transform(&u);
        for (lane, kernel) in kernels.chunks_exact_mut(9).enumerate() {
            for (value, values) in kernel.iter_mut().zip(&gradient) {
                *value = values.0[lane];
            }
        }
    }
}
