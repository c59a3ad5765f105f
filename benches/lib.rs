//! What the benchmarks share: criterion as each of them runs it.

use criterion::Criterion;

/// Criterion's defaults, after the font its reports need is registered (`criterion_group!`
/// then configures it from the command line). Its HTML reports draw with plotters, which recoat builds with the `ab_glyph` font backend:
/// that backend knows no system fonts, so without recoat's embedded one the first chart fails
/// (`FontUnavailable`), whatever fonts the machine has.
pub fn criterion() -> Criterion {
    recoat::viz::chart::register_sans_serif().expect("the embedded font loads");
    Criterion::default()
}
