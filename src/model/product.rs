//! Matrix products through the `gemm` crate, as every convolution here takes them, and the
//! epilogue the prediction engine applies to their output rows (bias, residual, ReLU).

/// A matrix in memory: its first value, then how many values apart its rows and its columns lie.
pub type Strided<P> = (P, usize, usize);

/// What a product does with the values already in its destination.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Destination {
    /// Writes over them without reading them (they may be anything).
    Overwrite,
    /// Adds the product to them.
    Accumulate,
}

/// `destination [m, n] = lhs [m, k] @ rhs [k, n]` (or `+=`, as `mode` says), through the `gemm`
/// crate (public for `cargo bench --bench gemm`, which times it at the network's shapes).
///
/// # Safety
/// Every value the shapes and strides reach lies inside its matrix's allocation, and nothing
/// else reads or writes the destination's values meanwhile.
pub unsafe fn multiply(
    [m, n, k]: [usize; 3],
    (destination, destination_row, destination_column): Strided<*mut f32>,
    (lhs, lhs_row, lhs_column): Strided<*const f32>,
    (rhs, rhs_row, rhs_column): Strided<*const f32>,
    mode: Destination,
    parallelism: gemm::Parallelism,
) {
    // SAFETY: as the caller guarantees. `gemm` computes `alpha * dst + beta * lhs @ rhs`,
    // reading the destination only where `read_dst` is true.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            destination,
            destination_column as isize,
            destination_row as isize,
            mode == Destination::Accumulate,
            lhs,
            lhs_column as isize,
            lhs_row as isize,
            rhs,
            rhs_column as isize,
            rhs_row as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            parallelism,
        );
    }
}

/// `values + bias (+ residual)`, through a ReLU if `relu`, in place, in one pass.
pub(super) fn finish_row(values: &mut [f32], bias: f32, residual: Option<&[f32]>, relu: bool) {
    match (residual, relu) {
        (Some(residual), true) => {
            for (value, &shortcut) in values.iter_mut().zip(residual) {
                *value = (*value + bias + shortcut).max(0.0);
            }
        }
        (Some(residual), false) => {
            for (value, &shortcut) in values.iter_mut().zip(residual) {
                *value = *value + bias + shortcut;
            }
        }
        (None, true) => values
            .iter_mut()
            .for_each(|value| *value = (*value + bias).max(0.0)),
        (None, false) => values.iter_mut().for_each(|value| *value += bias),
    }
}
