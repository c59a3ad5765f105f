//! Rendering the real WOMD scenarios in `../shared/data/womd/` (skipped when absent), the
//! `render` command's files and errors. Speed is `cargo bench --bench raster`.

use recoat::features::{SampleFilter, SceneIndex};
use recoat::raster::*;
use recoat::womd::{Scenario, ScenarioReader};
use std::path::{Path, PathBuf};
use tiny_skia::Pixmap;

const FILES: [&str; 3] = [
    "motion_data_one_scenario.tfrecord",
    "womd_scenario_input.tfrecord",
    "gpudrive_womd_5scenarios_lossy.tfrecord",
];

/// The shared files that are present; prints why it is empty.
fn real_files() -> Vec<PathBuf> {
    let dir = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/womd"));
    let present: Vec<PathBuf> = FILES
        .iter()
        .map(|f| dir.join(f))
        .filter(|p| p.exists())
        .collect();
    if present.is_empty() {
        eprintln!("skipped: no WOMD scenario file in {}", dir.display());
    }
    present
}

fn scenarios(files: &[PathBuf]) -> Vec<Scenario> {
    files
        .iter()
        .flat_map(|f| {
            ScenarioReader::open(f)
                .unwrap()
                .map(|r| r.unwrap().scenario)
        })
        .collect()
}

fn png_names(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn real_scenarios_render_for_all_their_agents_to_predict() {
    let files = real_files();
    if files.is_empty() {
        return;
    }
    let scenarios = scenarios(&files);
    let out = tempfile::tempdir().unwrap();
    let summary = render_files(&files, out.path(), &RenderOptions::default(), None).unwrap();
    let to_predict: usize = scenarios.iter().map(|s| s.tracks_to_predict.len()).sum();
    assert_eq!(summary.scenarios, scenarios.len());
    assert_eq!(summary.images + summary.skipped.total(), to_predict);
    let mut expected: Vec<String> = scenarios
        .iter()
        .flat_map(|s| {
            let set = SceneIndex::new(s).samples(&SampleFilter::default());
            set.samples
                .into_iter()
                .map(move |a| format!("{}_{}.png", s.id, a.track_id))
        })
        .collect();
    expected.sort();
    assert_eq!(png_names(out.path()), expected);
    for name in &expected {
        let png = Pixmap::load_png(out.path().join(name)).unwrap();
        assert_eq!((png.width(), png.height()), (RASTER_SIZE, RASTER_SIZE));
        let p = png.pixel(48, 120).unwrap();
        let red = palette::TARGET;
        assert_eq!(
            [p.red(), p.green(), p.blue()],
            [red.red(), red.green(), red.blue()],
            "{name}"
        );
        // Something besides the target: a map, agents.
        let lit = png
            .pixels()
            .iter()
            .filter(|p| p.red() > 0 || p.green() > 0 || p.blue() > 0)
            .count();
        assert!(lit > 2000, "{name}: {lit} pixels lit");
    }
    eprintln!("{summary}");
}

#[test]
fn sheets_and_filters() {
    let files = real_files();
    if files.is_empty() {
        return;
    }
    let scenarios = scenarios(&files);
    let first = &scenarios[0];
    let out = tempfile::tempdir().unwrap();
    let sheet = RenderOptions {
        sheet: true,
        ..RenderOptions::default()
    };
    let summary = render_files(&files, out.path(), &sheet, None).unwrap();
    assert_eq!(summary.sheets, scenarios.len());
    let sheet_png = Pixmap::load_png(out.path().join(format!("{}_sheet.png", first.id))).unwrap();
    assert!(sheet_png.width() > RASTER_SIZE);

    let track = first.tracks[first.tracks_to_predict[0].track_index].id;
    let one = RenderOptions {
        scenario: Some(first.id.clone()),
        agent: Some(track),
        sheet: false,
    };
    let out = tempfile::tempdir().unwrap();
    let summary = render_files(&files, out.path(), &one, None).unwrap();
    assert_eq!((summary.scenarios, summary.images), (1, 1));
    assert_eq!(
        png_names(out.path()),
        vec![format!("{}_{track}.png", first.id)]
    );

    let none = RenderOptions {
        scenario: Some("no-such-scenario".into()),
        ..RenderOptions::default()
    };
    let err = render_files(&files, out.path(), &none, None).unwrap_err();
    assert!(matches!(err, RenderError::NoMatch(_)), "{err}");
}

#[test]
fn unreadable_input_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("broken.tfrecord");
    std::fs::write(&bad, b"not a tfrecord at all, just some bytes").unwrap();
    let err = render_files(
        std::slice::from_ref(&bad),
        &dir.path().join("out"),
        &RenderOptions::default(),
        None,
    )
    .unwrap_err();
    assert!(err.to_string().contains("broken.tfrecord"), "{err}");
}
