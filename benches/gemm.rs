//! The paper's ResNet50 (240 px) as the matrix products its convolutions are, per image: for
//! every distinct shape (m = output channels, k = input channels x kernel area, n = output
//! positions), the forward `W[m,k] X[k,n]`, the weight gradient `dY[m,n] X^T[n,k]` and the input
//! gradient `W^T[k,m] dY[m,n]` (row-major, transposes as strides), on one thread and on two,
//! through the `gemm` crate as recoat's convolutions call it ([`recoat::model::multiply`]);
//! criterion's throughput is FLOP/s.
//! `all` runs every convolution of the network once (shapes repeated as the network repeats
//! them).
//!
//! With `--features blis`, BLIS too (blis-src builds its vendored source; `BLIS_CONFNAME=zen3`
//! builds only the Zen 3 kernels, the default builds every x86-64 one):
//!
//!   cargo bench -p recoat-benches --bench gemm [--features blis] [-- "1 thread/forward"]

use std::collections::BTreeMap;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};

#[cfg(feature = "blis")]
extern crate blis_src;

/// The distinct products of the paper's ResNet50 at 240 px, `(m, k, n)`, with how many of its
/// convolutions have each: the 7x7 stem with stride 2 (120x120 outputs), then the bottleneck
/// stages 3-4-6-3 of widths 64-512 over 60x60 (after the max-pool) halving (rounded up) at the
/// first block of each later stage, whose 3x3 convolution and projected shortcut carry the
/// stride.
fn products() -> BTreeMap<(usize, usize, usize), usize> {
    let mut shapes = BTreeMap::new();
    let mut add = |m: usize, k: usize, n: usize| *shapes.entry((m, k, n)).or_insert(0) += 1;
    add(64, 3 * 7 * 7, 120 * 120);
    let (mut size, mut channels) = (60usize, 64usize);
    for (stage, blocks) in [3usize, 4, 6, 3].into_iter().enumerate() {
        let width = 64 << stage;
        for block in 0..blocks {
            let stride = if stage > 0 && block == 0 { 2 } else { 1 };
            let out = size.div_ceil(stride);
            add(width, channels, size * size);
            add(width, width * 9, out * out);
            add(width * 4, width, out * out);
            if block == 0 {
                add(width * 4, channels, out * out);
            }
            channels = width * 4;
            size = out;
        }
    }
    shapes
}

/// One product `C[rows, cols] = A[rows, inner] B[inner, cols]`, A stored transposed
/// (`[inner, rows]`) or B (`[cols, inner]`) where asked.
#[derive(Clone, Copy)]
struct Product {
    rows: usize,
    inner: usize,
    cols: usize,
    a_transposed: bool,
    b_transposed: bool,
}

impl Product {
    /// The forward and the two gradients of the convolution `(m, k, n)`.
    fn of(kind: &str, (m, k, n): (usize, usize, usize)) -> Product {
        let (rows, inner, cols, a_transposed, b_transposed) = match kind {
            "forward" => (m, k, n, false, false),
            "weight gradient" => (m, n, k, false, true),
            _ => (k, m, n, true, false),
        };
        Product {
            rows,
            inner,
            cols,
            a_transposed,
            b_transposed,
        }
    }

    fn flop(&self) -> u64 {
        2 * (self.rows * self.inner * self.cols) as u64
    }

    /// Operands of the right sizes (their values do not change the time: no subnormals).
    fn operands(&self) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        (
            vec![0.5; self.rows * self.inner],
            vec![0.25; self.inner * self.cols],
            vec![0.0; self.rows * self.cols],
        )
    }

    /// Through recoat's own call of the `gemm` crate ([`recoat::model::multiply`]).
    fn with_gemm(&self, a: &[f32], b: &[f32], c: &mut [f32], threads: usize) {
        let (rows, inner, cols) = (self.rows, self.inner, self.cols);
        let (a_row, a_column) = if self.a_transposed {
            (1, rows)
        } else {
            (inner, 1)
        };
        let (b_row, b_column) = if self.b_transposed {
            (1, inner)
        } else {
            (cols, 1)
        };
        let parallelism = match threads {
            1 => gemm::Parallelism::None,
            n => gemm::Parallelism::Rayon(n),
        };
        // SAFETY: the strides describe `a`, `b` and `c` of the sizes `operands` gives.
        unsafe {
            recoat::model::multiply(
                [rows, cols, inner],
                (c.as_mut_ptr(), cols, 1),
                (a.as_ptr(), a_row, a_column),
                (b.as_ptr(), b_row, b_column),
                recoat::model::Destination::Overwrite,
                parallelism,
            );
        }
    }

    #[cfg(feature = "blis")]
    fn with_blis(&self, a: &[f32], b: &[f32], c: &mut [f32]) {
        use cblas_sys::{CBLAS_LAYOUT, CBLAS_TRANSPOSE, cblas_sgemm};
        let transpose = |t: bool| match t {
            true => CBLAS_TRANSPOSE::CblasTrans,
            false => CBLAS_TRANSPOSE::CblasNoTrans,
        };
        let lda = if self.a_transposed {
            self.rows
        } else {
            self.inner
        };
        let ldb = if self.b_transposed {
            self.inner
        } else {
            self.cols
        };
        // SAFETY: the leading dimensions describe `a`, `b` and `c` of the sizes `operands` gives.
        unsafe {
            cblas_sgemm(
                CBLAS_LAYOUT::CblasRowMajor,
                transpose(self.a_transposed),
                transpose(self.b_transposed),
                self.rows as i32,
                self.cols as i32,
                self.inner as i32,
                1.0,
                a.as_ptr(),
                lda as i32,
                b.as_ptr(),
                ldb as i32,
                0.0,
                c.as_mut_ptr(),
                self.cols as i32,
            );
        }
    }
}

#[cfg(feature = "blis")]
unsafe extern "C" {
    fn bli_thread_set_num_threads(n: i64);
}

const KINDS: [&str; 3] = ["forward", "weight gradient", "input gradient"];

fn benches(c: &mut Criterion) {
    let shapes = products();
    for threads in [1, 2] {
        #[cfg(feature = "blis")]
        // SAFETY: BLIS's global thread count, set before any product of this group runs.
        unsafe {
            bli_thread_set_num_threads(threads as i64)
        };
        let name = if threads == 1 {
            "1 thread"
        } else {
            "2 threads"
        };
        let mut group = c.benchmark_group(name);
        group
            .sample_size(10)
            .warm_up_time(Duration::from_millis(100))
            .measurement_time(Duration::from_millis(300));
        for kind in KINDS {
            for (&shape, _) in &shapes {
                let product = Product::of(kind, shape);
                let (a, b, mut out) = product.operands();
                let label = format!("{}x{}x{}", shape.0, shape.1, shape.2);
                group.throughput(Throughput::Elements(product.flop()));
                group.bench_function(BenchmarkId::new(format!("{kind}/gemm"), &label), |bench| {
                    bench.iter(|| product.with_gemm(&a, &b, &mut out, threads))
                });
                #[cfg(feature = "blis")]
                group.bench_function(BenchmarkId::new(format!("{kind}/blis"), &label), |bench| {
                    bench.iter(|| product.with_blis(&a, &b, &mut out))
                });
            }
            // The whole network's products once, each shape as often as the network has it.
            let all: Vec<(Product, usize)> = shapes
                .iter()
                .map(|(&shape, &count)| (Product::of(kind, shape), count))
                .collect();
            let operands: Vec<_> = all.iter().map(|(p, _)| p.operands()).collect();
            let flop: u64 = all.iter().map(|(p, count)| p.flop() * *count as u64).sum();
            group.throughput(Throughput::Elements(flop));
            let mut outs: Vec<Vec<f32>> = operands.iter().map(|(_, _, c)| c.clone()).collect();
            group.bench_function(BenchmarkId::new(format!("{kind}/gemm"), "all"), |bench| {
                bench.iter(|| {
                    for (((product, count), (a, b, _)), out) in
                        all.iter().zip(&operands).zip(&mut outs)
                    {
                        for _ in 0..*count {
                            product.with_gemm(a, b, out, threads);
                        }
                    }
                })
            });
        }
        group.finish();
    }
}

criterion_group! {
    name = gemm_products;
    config = recoat_benches::criterion();
    targets = benches
}
criterion_main!(gemm_products);
