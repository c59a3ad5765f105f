//! The `recoat view --html` page in a real browser: headless Chromium (Debian's package, which
//! `.ci/run` installs) loads it from a file with no console message, draws a canvas that is not
//! blank, and moving the slider (the page's `#step=N` sets it and fires its input event, as a
//! user's drag does) changes the frame. Skipped, with the reason printed, without Chromium.

use crate::common::{self, ok, recoat, synth};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const WIDTH: u32 = 900;
const HEIGHT: u32 = 700;
/// The control bar's height is under this; the canvas is below it.
const BAR_PX: u32 = 110;

fn chromium() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .flat_map(|name| std::env::split_paths(&path).map(move |dir| dir.join(name)))
        .find(|p| p.is_file())
}

/// A screenshot of `page#fragment` and what the browser logged.
fn screenshot(browser: &Path, page: &Path, fragment: &str, out: &Path) -> (Vec<u8>, String) {
    let profile = tempfile::tempdir().unwrap();
    let mut child = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--enable-logging=stderr",
            "--v=0",
            "--hide-scrollbars",
            "--virtual-time-budget=3000",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg(format!("--window-size={WIDTH},{HEIGHT}"))
        .arg(format!("--screenshot={}", out.display()))
        .arg(format!("file://{}#{fragment}", page.display()))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("chromium starts");
    let stderr = child.stderr.take().unwrap();
    let log = std::thread::spawn(move || std::io::read_to_string(stderr).unwrap_or_default());
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(120) {
            child.kill().unwrap();
            panic!("chromium took over two minutes");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let log = log.join().unwrap();
    let png = std::fs::read(out).unwrap_or_else(|e| panic!("no screenshot ({e}): {log}"));
    (png, log)
}

/// RGB pixels of the canvas area (below the bar) of a screenshot.
fn canvas_pixels(png_bytes: &[u8]) -> Vec<[u8; 3]> {
    let mut reader = png::Decoder::new(std::io::Cursor::new(png_bytes))
        .read_info()
        .unwrap();
    let mut buffer = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buffer).unwrap();
    let channels = info.color_type.samples();
    assert_eq!((info.width, info.height), (WIDTH, HEIGHT));
    buffer[..info.buffer_size()]
        .chunks_exact(channels)
        .skip((BAR_PX * WIDTH) as usize)
        .map(|p| [p[0], p[1], p[2]])
        .collect()
}

#[test]
fn the_page_plays_in_headless_chromium() {
    let Some(browser) = chromium() else {
        eprintln!("skipped: no chromium on PATH (apt-get install chromium)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let data = synth(&dir.path().join("data"), 1, 4);
    let p = common::cv_predictions(&data, &dir.path().join("cv.jsonl"));
    let p = p.as_str();
    let page = dir.path().join("page.html");
    ok(&recoat(&[
        "view",
        &data,
        "--html",
        page.to_str().unwrap(),
        "--predictions",
        p,
    ]));
    let (first, log) = screenshot(&browser, &page, "step=0", &dir.path().join("0.png"));
    let console: Vec<&str> = log.lines().filter(|l| l.contains("CONSOLE")).collect();
    assert!(console.is_empty(), "the page logged: {console:#?}");
    let first = canvas_pixels(&first);
    let colours: std::collections::HashSet<[u8; 3]> = first.iter().copied().collect();
    assert!(
        colours.len() > 50,
        "a blank canvas: {} colours",
        colours.len()
    );
    let (later, log) = screenshot(&browser, &page, "step=60", &dir.path().join("60.png"));
    assert!(!log.contains("CONSOLE"), "{log}");
    let later = canvas_pixels(&later);
    let changed = first.iter().zip(&later).filter(|(a, b)| a != b).count();
    assert!(
        changed > 200,
        "the slider moved but only {changed} pixels changed"
    );
}
