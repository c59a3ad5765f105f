//! What the benchmarks share: criterion as each of them runs it.

use criterion::Criterion;

/// Criterion, configured from the command line, after the font its reports need is registered.
/// Its HTML reports draw with plotters, which recoat builds with the `ab_glyph` font backend:
/// that backend knows no system fonts, so without recoat's embedded one the first chart fails
/// (`FontUnavailable`), whatever fonts the machine has.
pub fn criterion() -> Criterion {
    recoat::viz::chart::register_sans_serif().expect("the embedded font loads");
    Criterion::default().configure_from_args()
}
