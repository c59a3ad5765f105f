//! Winograd's convolution and kernel gradient against the direct ones.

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
                        for (k, &kernel) in weight[(o * d_input + i) * 9..][..9].iter().enumerate()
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
        let channel_major = move |c, _: usize, n, y, x| ((c * batch + n) * height + y) * width + x;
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
        for ((order, at), sharing) in orders
            .into_iter()
            .flat_map(|order| [Sharing::ByTiles, Sharing::ByIndex].map(|sharing| (order, sharing)))
        {
            let grid = || TileGrid::new(order, [batch, height, width]);
            let direct = direct(&input, &weight, dims, at);
            let run = |kernel: &Winograd, input: &[f32], len, finish| {
                let mut output = vec![MaybeUninit::new(f32::NAN); len];
                kernel.apply_shared(sharing, input, grid(), &mut output, finish);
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
                        "{dims:?} {order:?} {sharing:?} residual {with_residual} relu {relu}, value \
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
                "{dims:?} {order:?} {sharing:?}: <conv x, y> = {forward}, <x, conv_transposed y> = \
                 {backward}"
            );
            // The kernel's gradient: dW[o][i][k] = sum over samples and positions of
            // dY[o](y, x) * X[i](y + ky - 1, x + kx - 1).
            let kernel_gradient =
                kernel_gradient_shared(sharing, &input, &gradient, [d_output, d_input], grid());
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
                    "{dims:?} {order:?} {sharing:?}: kernel gradient {index}: {actual} against {expected}"
                );
            }
        }
    }
}

/// The stages' 3x3s at batch 8 (`[channels, side]`) share their products as the values they
/// move say: the convolution by index only at the last stage, whose 16 MiB kernel transform
/// read once per chunk outweighs its 128 tiles; the kernel gradient from the third stage on,
/// where each thread's `dU` outgrows the tiles' transforms. The last stage's choice holds at
/// batches 1 to 32.
#[test]
fn small_maps_of_many_channels_share_by_index() {
    use Sharing::{ByIndex, ByTiles};
    let grid = |batch, side| TileGrid::new(PlaneOrder::ChannelMajor, [batch, side, side]);
    for ([channels, side], convolution, kernel_gradient) in [
        ([64, 60], ByTiles, ByTiles),
        ([128, 30], ByTiles, ByTiles),
        ([256, 15], ByTiles, ByIndex),
        ([512, 8], ByIndex, ByIndex),
    ] {
        let (grid, pairs) = (grid(8, side), [channels, channels]);
        assert_eq!(
            Sharing::for_convolution(&grid, pairs),
            convolution,
            "{channels}"
        );
        assert_eq!(
            Sharing::for_kernel_gradient(&grid, pairs),
            kernel_gradient,
            "{channels}"
        );
    }
    for batch in [1, 32] {
        let grid = grid(batch, 8);
        assert_eq!(
            Sharing::for_convolution(&grid, [512, 512]),
            ByIndex,
            "batch {batch}"
        );
        assert_eq!(
            Sharing::for_kernel_gradient(&grid, [512, 512]),
            ByIndex,
            "batch {batch}"
        );
    }
}
