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
//!
//! With `RECOAT_OPENBLAS` naming an OpenBLAS library, OpenBLAS too, loaded at run time: a
//! system `libopenblas.so`, or the one numpy's wheel ships (`numpy.libs/libscipy_openblas64_*.so`,
//! whose symbols carry scipy's prefix and take 64-bit sizes). No crate builds OpenBLAS without a
//! download, so it is measured, not linked.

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

/// CBLAS's constants: row-major storage, no transpose, transpose.
const CBLAS_ROW_MAJOR: i32 = 101;
const CBLAS_NO_TRANS: i32 = 111;
const CBLAS_TRANS: i32 = 112;

/// `cblas_sgemm` with OpenBLAS's integer width `I` (`i32`, or `i64` in numpy's build).
type Sgemm<I> = unsafe extern "C" fn(
    i32,
    i32,
    i32,
    I,
    I,
    I,
    f32,
    *const f32,
    I,
    *const f32,
    I,
    f32,
    *mut f32,
    I,
) -> ();

/// An OpenBLAS library's `sgemm` and thread count, in either integer width.
enum OpenBlas {
    Lp64(Sgemm<i32>, unsafe extern "C" fn(i32)),
    Ilp64(Sgemm<i64>, unsafe extern "C" fn(i32)),
}

impl OpenBlas {
    /// The library `RECOAT_OPENBLAS` names, if set; kept loaded for the process's life.
    fn load() -> Option<Self> {
        let path = std::env::var_os("RECOAT_OPENBLAS")?;
        // SAFETY: OpenBLAS's initialisers only set up its thread pool and CPU dispatch.
        let library = unsafe { libloading::Library::new(&path) }
            .unwrap_or_else(|error| panic!("RECOAT_OPENBLAS={path:?}: {error}"));
        let library: &'static libloading::Library = Box::leak(Box::new(library));
        // SAFETY: the symbols are OpenBLAS's, of the types CBLAS and OpenBLAS declare them.
        unsafe {
            if let Ok(sgemm) = library.get::<Sgemm<i32>>(b"cblas_sgemm") {
                let threads = library.get(b"openblas_set_num_threads").expect("OpenBLAS");
                return Some(Self::Lp64(*sgemm, *threads));
            }
            let sgemm = library.get::<Sgemm<i64>>(b"scipy_cblas_sgemm64_");
            let threads = library.get(b"scipy_openblas_set_num_threads64_");
            match (sgemm, threads) {
                (Ok(sgemm), Ok(threads)) => Some(Self::Ilp64(*sgemm, *threads)),
                _ => panic!("RECOAT_OPENBLAS={path:?}: no cblas_sgemm"),
            }
        }
    }

    fn set_threads(&self, threads: usize) {
        // SAFETY: OpenBLAS's global thread count, set before any product of a group runs.
        unsafe {
            match self {
                Self::Lp64(_, set) | Self::Ilp64(_, set) => set(threads as i32),
            }
        }
    }

    /// `product` through OpenBLAS's row-major `sgemm`.
    fn multiply(&self, product: &Product, a: &[f32], b: &[f32], c: &mut [f32]) {
        let transpose = |t: bool| if t { CBLAS_TRANS } else { CBLAS_NO_TRANS };
        let (ta, tb) = (
            transpose(product.a_transposed),
            transpose(product.b_transposed),
        );
        let (rows, inner, cols) = (product.rows, product.inner, product.cols);
        let lda = if product.a_transposed { rows } else { inner };
        let ldb = if product.b_transposed { inner } else { cols };
        let (a, b, c) = (a.as_ptr(), b.as_ptr(), c.as_mut_ptr());
        let sizes = [rows, cols, inner, lda, ldb];
        // SAFETY: the leading dimensions describe `a`, `b` and `c` of the sizes `operands` gives.
        unsafe {
            match self {
                Self::Lp64(sgemm, _) => call(*sgemm, (ta, tb), sizes, (a, b, c)),
                Self::Ilp64(sgemm, _) => call(*sgemm, (ta, tb), sizes, (a, b, c)),
            }
        }
    }
}

/// `C = A B` through `sgemm` (row-major, transposes `ta` and `tb`), its sizes `[rows, cols,
/// inner, lda, ldb]` in OpenBLAS's integer width `I`.
///
/// # Safety
/// The sizes must describe `a`, `b` and `c` (`ldc` = `cols`).
unsafe fn call<I: Copy + TryFrom<usize>>(
    sgemm: Sgemm<I>,
    (ta, tb): (i32, i32),
    sizes: [usize; 5],
    (a, b, c): (*const f32, *const f32, *mut f32),
) {
    let [rows, cols, inner, lda, ldb] =
        sizes.map(|n| I::try_from(n).unwrap_or_else(|_| panic!("{n}: too large for OpenBLAS")));
    // SAFETY: as the caller guarantees.
    unsafe {
        sgemm(
            CBLAS_ROW_MAJOR,
            ta,
            tb,
            rows,
            cols,
            inner,
            1.0,
            a,
            lda,
            b,
            ldb,
            0.0,
            c,
            cols,
        )
    }
}

const KINDS: [&str; 3] = ["forward", "weight gradient", "input gradient"];

fn benches(c: &mut Criterion) {
    let shapes = products();
    let openblas = OpenBlas::load();
    for threads in [1, 2] {
        if let Some(openblas) = &openblas {
            openblas.set_threads(threads);
        }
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
                if let Some(openblas) = &openblas {
                    let id = BenchmarkId::new(format!("{kind}/openblas"), &label);
                    group.bench_function(id, |bench| {
                        bench.iter(|| openblas.multiply(&product, &a, &b, &mut out))
                    });
                }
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
            let mut network =
                |library: &str, multiply: &dyn Fn(&Product, &[f32], &[f32], &mut [f32])| {
                    group.bench_function(
                        BenchmarkId::new(format!("{kind}/{library}"), "all"),
                        |bench| {
                            bench.iter(|| {
                                for (((product, count), (a, b, _)), out) in
                                    all.iter().zip(&operands).zip(&mut outs)
                                {
                                    for _ in 0..*count {
                                        multiply(product, a, b, out);
                                    }
                                }
                            })
                        },
                    );
                };
            network("gemm", &|product, a, b, out| {
                product.with_gemm(a, b, out, threads)
            });
            if let Some(openblas) = &openblas {
                network("openblas", &|product, a, b, out| {
                    openblas.multiply(product, a, b, out)
                });
            }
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
