//! The geometry of unfolding a convolution's input (im2col): which input value each row of the
//! unfolded matrix holds at each output position, for feature maps in either plane order. The
//! training kernels ([`super::convolution`]) and the prediction engine ([`super::fused`]) build
//! their matrix products on it.

use std::mem::MaybeUninit;

use burn::backend::ops::ConvOptions;

/// How a batch of feature maps orders its `[height, width]` planes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum PlaneOrder {
    /// `[batch, channels, height, width]`, Burn's layout.
    SampleMajor,
    /// `[channels, batch, height, width]`: a channel's planes for the whole batch side by side,
    /// so that a 1x1 convolution of the batch is one matrix product ([`super::fused`]).
    ChannelMajor,
}

/// The geometry of a convolution: its input `[batch, d_input, height, width]` (planes in
/// `input_order`), its kernel `[d_output, d_input, kernel...]` and its output.
#[derive(Clone, Debug)]
pub(super) struct Unfolding {
    pub(super) batch: usize,
    pub(super) d_input: usize,
    pub(super) d_output: usize,
    pub(super) height: usize,
    pub(super) width: usize,
    pub(super) kernel: [usize; 2],
    pub(super) out: [usize; 2],
    pub(super) stride: [usize; 2],
    pub(super) padding: [usize; 2],
    pub(super) padding_end: [usize; 2],
    pub(super) dilation: [usize; 2],
    pub(super) input_order: PlaneOrder,
}

/// How a convolution's kernel slides over its input, as [`Unfolding::new`] takes it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct ConvWindow {
    pub(super) kernel: [usize; 2],
    pub(super) stride: [usize; 2],
    /// Before (top, left) and after (bottom, right).
    pub(super) padding: [[usize; 2]; 2],
    pub(super) dilation: [usize; 2],
}

impl ConvWindow {
    /// A 3x3 kernel of stride 1 and padding 1, whose output has its input's size: the one
    /// Winograd's F(2x2, 3x3) takes ([`super::winograd`]).
    pub(super) const SAME_SIZE_3X3: Self = Self {
        kernel: [3, 3],
        stride: [1, 1],
        padding: [[1, 1], [1, 1]],
        dilation: [1, 1],
    };

    /// The geometry of `options` for a kernel of `kernel` positions.
    pub(super) fn of(kernel: [usize; 2], options: &ConvOptions<2>) -> Self {
        Self {
            kernel,
            stride: options.stride,
            padding: [options.padding_begin(), options.padding_end()],
            dilation: options.dilation,
        }
    }
}

impl Unfolding {
    /// How this convolution's kernel slides over its input.
    pub(super) fn window(&self) -> ConvWindow {
        ConvWindow {
            kernel: self.kernel,
            stride: self.stride,
            padding: [self.padding, self.padding_end],
            dilation: self.dilation,
        }
    }

    /// The convolution of `input` `[batch, d_input, height, width]` (planes in `input_order`)
    /// into `d_output` channels; `None` for an empty batch or output.
    pub(super) fn new(
        [batch, d_input, height, width]: [usize; 4],
        d_output: usize,
        window: ConvWindow,
        input_order: PlaneOrder,
    ) -> Option<Self> {
        let ConvWindow {
            kernel,
            stride,
            padding: [padding, padding_end],
            dilation,
        } = window;
        // Output side: (input + both paddings - the kernel's reach) / stride + 1.
        let out_side = |axis: usize, side: usize| {
            let reach = dilation[axis] * (kernel[axis] - 1) + 1;
            (side + padding[axis] + padding_end[axis])
                .checked_sub(reach)
                .map(|span| span / stride[axis] + 1)
        };
        let out = [out_side(0, height)?, out_side(1, width)?];
        let unfolding = Self {
            batch,
            d_input,
            d_output,
            height,
            width,
            kernel,
            out,
            stride,
            padding,
            padding_end,
            dilation,
            input_order,
        };
        (batch > 0 && unfolding.positions() > 0).then_some(unfolding)
    }

    /// Where the unfolded input over the output `lines` already lies in the input itself: the
    /// index of its first value and how many values apart its rows are. `Some` for a 1x1 kernel
    /// at stride 1 without padding, whose rows are the input's channels, for lines of one
    /// sample (any lines of channel-major planes, whose positions run on across samples).
    pub(super) fn in_place(&self, lines: &std::ops::Range<usize>) -> Option<(usize, usize)> {
        let plane = self.height * self.width;
        let row_distance = match self.input_order {
            PlaneOrder::SampleMajor => plane,
            PlaneOrder::ChannelMajor => self.batch * plane,
        };
        let (sample, oy) = (lines.start / self.out[0], lines.start % self.out[0]);
        self.pointwise()
            .then(|| (self.plane_start(sample, 0) + oy * self.width, row_distance))
    }

    /// The unfolded input over the output `lines` (`[rows, lines * out_width]`): where it lies
    /// in `x` itself ([`Self::in_place`]), else unfolded into `buffer`; with how many values
    /// apart its rows are.
    pub(super) fn unfolded<'a>(
        &self,
        x: &'a [f32],
        lines: std::ops::Range<usize>,
        buffer: &'a mut Vec<f32>,
    ) -> (&'a [f32], usize) {
        if let Some((start, row_distance)) = self.in_place(&lines) {
            return (&x[start..], row_distance);
        }
        let width = lines.len() * self.out[1];
        buffer.resize(self.rows() * width, 0.0);
        // SAFETY: the same layout; `unfold_row` writes only initialised values, so the buffer
        // stays initialised.
        let slots = unsafe { &mut *(&mut buffer[..] as *mut [f32] as *mut [MaybeUninit<f32>]) };
        for (row, values) in slots.chunks_mut(width).enumerate() {
            self.unfold_row(x, row, lines.clone(), values);
        }
        (&buffer[..], width)
    }

    /// Whether the kernel is 1x1 at stride 1 without padding: each output position reads the
    /// input position it lies at, so the unfolded input is the input itself.
    pub(super) fn pointwise(&self) -> bool {
        self.kernel == [1, 1]
            && self.stride == [1, 1]
            && self.padding == [0, 0]
            && self.padding_end == [0, 0]
    }

    /// Where the plane of `channel` in `sample` starts in the input.
    pub(super) fn plane_start(&self, sample: usize, channel: usize) -> usize {
        let plane = match self.input_order {
            PlaneOrder::SampleMajor => sample * self.d_input + channel,
            PlaneOrder::ChannelMajor => channel * self.batch + sample,
        };
        plane * self.height * self.width
    }

    /// The output rows in tiles of at least `positions_per_tile` positions (whole rows; the last
    /// tile may be shorter).
    pub(super) fn tiles(&self, positions_per_tile: usize) -> Vec<std::ops::Range<usize>> {
        let [out_height, out_width] = self.out;
        let tile_rows = positions_per_tile.div_ceil(out_width).clamp(1, out_height);
        (0..out_height)
            .step_by(tile_rows)
            .map(|first| first..(first + tile_rows).min(out_height))
            .collect()
    }

    /// Rows of the unfolded input: input channel, then kernel row and column (the order of the
    /// kernel's own layout).
    pub(super) fn rows(&self) -> usize {
        self.d_input * self.kernel[0] * self.kernel[1]
    }

    /// Output positions per sample.
    pub(super) fn positions(&self) -> usize {
        self.out[0] * self.out[1]
    }

    /// The output lines (sample, then output row: `sample * out_height + row`) of `out_rows`
    /// in `sample`.
    pub(super) fn lines(
        &self,
        sample: usize,
        out_rows: std::ops::Range<usize>,
    ) -> std::ops::Range<usize> {
        let first = sample * self.out[0];
        first + out_rows.start..first + out_rows.end
    }

    /// Writes `values`, row `row` of the unfolded input over the output `lines` (see
    /// [`Self::lines`]; then output column): the input values the row's kernel position meets
    /// there, zero over the padding.
    pub(super) fn unfold_row(
        &self,
        x: &[f32],
        row: usize,
        lines: std::ops::Range<usize>,
        values: &mut [MaybeUninit<f32>],
    ) {
        let [out_height, out_width] = self.out;
        let zero = MaybeUninit::new(0.0);
        let (channel, kernel_y, ox_range, ix_start) = self.row_position(row);
        let plane_size = self.height * self.width;
        for (line, output) in lines.zip(values.chunks_mut(out_width)) {
            let (sample, oy) = (line / out_height, line % out_height);
            let iy = self.input_row(oy, kernel_y);
            let Some(iy) = iy.filter(|_| !ox_range.is_empty()) else {
                output.fill(zero);
                continue;
            };
            output[..ox_range.start].fill(zero);
            output[ox_range.end..].fill(zero);
            let plane = &x[self.plane_start(sample, channel)..][..plane_size];
            let input = &plane[iy * self.width..][..self.width];
            let output = &mut output[ox_range.clone()];
            if self.stride[1] == 1 {
                output.write_copy_of_slice(&input[ix_start..ix_start + output.len()]);
            } else {
                let inputs = input[ix_start..].iter().step_by(self.stride[1]);
                for (output, &input) in output.iter_mut().zip(inputs) {
                    output.write(input);
                }
            }
        }
    }

    /// Adds `values`, row `row` of the unfolded input's gradient over output rows `out_rows` of
    /// one sample (laid out as [`Self::unfold_row`] writes them), onto the input positions they
    /// were unfolded from, in `planes`: the sample's `[d_input, height, width]`.
    pub(super) fn fold_row(
        &self,
        values: &[f32],
        row: usize,
        out_rows: std::ops::Range<usize>,
        planes: &mut [f32],
    ) {
        let (channel, kernel_y, ox_range, ix_start) = self.row_position(row);
        if ox_range.is_empty() {
            return;
        }
        let plane_size = self.height * self.width;
        let plane = &mut planes[channel * plane_size..][..plane_size];
        for (oy, output) in out_rows.zip(values.chunks(self.out[1])) {
            let Some(iy) = self.input_row(oy, kernel_y) else {
                continue;
            };
            let input = &mut plane[iy * self.width..][..self.width];
            let inputs = input[ix_start..].iter_mut().step_by(self.stride[1]);
            for (input, &output) in inputs.zip(&output[ox_range.clone()]) {
                *input += output;
            }
        }
    }

    /// Where row `row` of the unfolded input reads: its input channel, its kernel row, and (as
    /// [`Self::column_range`]) the output columns that meet the input and the first one's input
    /// column.
    pub(super) fn row_position(&self, row: usize) -> (usize, usize, std::ops::Range<usize>, usize) {
        let [kernel_height, kernel_width] = self.kernel;
        let (ox_range, ix_start) = self.column_range(row % kernel_width);
        (
            row / (kernel_height * kernel_width),
            row / kernel_width % kernel_height,
            ox_range,
            ix_start,
        )
    }

    /// The input row that output row `oy` reads at kernel row `kernel_y`; `None` in the padding.
    pub(super) fn input_row(&self, oy: usize, kernel_y: usize) -> Option<usize> {
        (oy * self.stride[0] + kernel_y * self.dilation[0])
            .checked_sub(self.padding[0])
            .filter(|&iy| iy < self.height)
    }

    /// The output columns whose input at kernel column `kernel_x` lies inside the input (not in
    /// the padding), and the input column of the first.
    pub(super) fn column_range(&self, kernel_x: usize) -> (std::ops::Range<usize>, usize) {
        let (stride, padding) = (self.stride[1], self.padding[1]);
        let offset = kernel_x * self.dilation[1];
        // Output column o reads input column o * stride + offset - padding.
        let first = padding.saturating_sub(offset).div_ceil(stride);
        let end = (self.width + padding)
            .checked_sub(offset)
            .map_or(0, |limit| limit.div_ceil(stride))
            .min(self.out[1]);
        if first >= end {
            return (0..0, 0);
        }
        (first..end, first * stride + offset - padding)
    }
}
