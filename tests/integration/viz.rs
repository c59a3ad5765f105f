//! `recoat animate` and `recoat view` on synthetic scenarios and the real WOMD samples (skipped
//! when absent): frame count and size, agents drawn where their states say in the first and last
//! frames, predictions side by side, joint predictions, determinism, and the refusals. The page in
//! a real browser is the `viz_browser` module; speed is `cargo bench --bench animate`.

use crate::common::{self, cv_predictions, ok, recoat, shared_file, stderr, synth};
use recoat::predict::records::{InteractionPrediction, write_jsonl};
use recoat::viz::animate::Animation;
use recoat::viz::scene::{agent_color, palette};
use recoat::womd::{AgentType, Scenario};
use std::path::{Path, PathBuf};

/// The frames of a GIF, each composed over the one before as a viewer shows them (RGBA).
fn gif_frames(path: &Path) -> (u32, u32, Vec<Vec<u8>>) {
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::RGBA);
    let mut decoder = options
        .read_info(std::fs::File::open(path).unwrap())
        .unwrap();
    let (w, h) = (decoder.width() as usize, decoder.height() as usize);
    let mut canvas = vec![0u8; w * h * 4];
    let mut frames = Vec::new();
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        let (left, top, fw) = (
            frame.left as usize,
            frame.top as usize,
            frame.width as usize,
        );
        for (y, row) in frame.buffer.chunks_exact(fw * 4).enumerate() {
            for (x, p) in row.chunks_exact(4).enumerate() {
                // Transparent pixels show the frame before.
                if p[3] != 0 {
                    let i = ((top + y) * w + left + x) * 4;
                    canvas[i..i + 4].copy_from_slice(p);
                }
            }
        }
        frames.push(canvas.clone());
    }
    (w as u32, h as u32, frames)
}

fn pixel(frame: &[u8], width: u32, (x, y): (f32, f32)) -> [u8; 3] {
    let i = (y as usize * width as usize + x as usize) * 4;
    [frame[i], frame[i + 1], frame[i + 2]]
}

fn rgb(c: tiny_skia::ColorU8) -> [u8; 3] {
    [c.red(), c.green(), c.blue()]
}

fn files_in(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
}

/// A vehicle valid at `step` whose centre is far from the frame's edges, from every other agent
/// and from the labelled tracks (whose labels could cover it): (track index, pixel).
fn lone_vehicle(
    scenario: &Scenario,
    animation: &Animation,
    steps: &[usize],
) -> Option<(usize, Vec<(f32, f32)>)> {
    let view = animation.view();
    let labelled: Vec<usize> = scenario
        .tracks_to_predict
        .iter()
        .map(|r| r.track_index)
        .chain([scenario.sdc_track_index])
        .collect();
    (0..scenario.tracks.len()).find_map(|i| {
        let track = &scenario.tracks[i];
        if track.agent_type != AgentType::Vehicle || labelled.contains(&i) {
            return None;
        }
        let mut pixels = Vec::new();
        for &step in steps {
            let s = track.states.get(step).filter(|s| s.valid)?;
            let (x, y) = view.to_pixel(s.x, s.y);
            let inside = |v: f32, size: u32| v > size as f32 * 0.15 && v < size as f32 * 0.75;
            if !(inside(x, view.width) && inside(y, view.height)) {
                return None;
            }
            let crowded = scenario.tracks.iter().enumerate().any(|(j, other)| {
                let o = other.states.get(step).filter(|o| o.valid);
                let near = if labelled.contains(&j) { 25.0 } else { 6.0 };
                j != i && o.is_some_and(|o| (o.x - s.x).hypot(o.y - s.y) < near)
            });
            if crowded {
                return None;
            }
            pixels.push((x, y));
        }
        Some((i, pixels))
    })
}

#[test]
fn animate_writes_a_frame_per_step_with_agents_where_their_states_say() {
    let dir = tempfile::tempdir().unwrap();
    let data = synth(&dir.path().join("data"), 3, 11);
    let out = dir.path().join("gif");
    let o = ok(&recoat(&[
        "animate",
        &data,
        "--out",
        out.to_str().unwrap(),
        "--size",
        "240",
    ]));
    assert!(o.contains("3 animations"), "{o}");
    let scenarios = common::read_all(&common::first_file(Path::new(&data)));
    let files = files_in(&out);
    assert_eq!(files.len(), 3);
    let mut checked = 0;
    for scenario in &scenarios {
        let path = out.join(format!("{}.gif", recoat::raster::file_stem(&scenario.id)));
        let (w, h, frames) = gif_frames(&path);
        assert_eq!((w, h), (240, 240));
        assert_eq!(frames.len(), scenario.num_steps());
        let animation = Animation::new(scenario, &[], 240).unwrap();
        let last = scenario.num_steps() - 1;
        let Some((_, pixels)) = lone_vehicle(scenario, &animation, &[0, last]) else {
            continue;
        };
        // The box is there in the GIF's first and last frames, in the vehicle colour exactly
        // (the palette keeps the scene's key colours).
        for (frame, at) in [&frames[0], &frames[last]].into_iter().zip(&pixels) {
            assert_eq!(pixel(frame, w, *at), rgb(agent_color(AgentType::Vehicle)));
        }
        checked += 1;
    }
    assert!(checked > 0, "no lone vehicle in the synthetic scenarios");
}

#[test]
fn the_library_draws_the_box_and_moves_it() {
    let dir = tempfile::tempdir().unwrap();
    let data = synth(&dir.path().join("data"), 3, 11);
    let scenarios = common::read_all(&common::first_file(Path::new(&data)));
    let mut checked = 0;
    for scenario in &scenarios {
        let mut animation = Animation::new(scenario, &[], 200).unwrap();
        let last = animation.num_frames() - 1;
        let Some((i, pixels)) = lone_vehicle(scenario, &animation, &[0, last]) else {
            continue;
        };
        let track = &scenario.tracks[i];
        for (step, at) in [0, last].into_iter().zip(&pixels) {
            let frame = animation.draw(step);
            let p = frame.pixel(at.0 as u32, at.1 as u32).unwrap();
            assert_eq!(
                [p.red(), p.green(), p.blue()],
                rgb(agent_color(track.agent_type))
            );
        }
        // Where the box was at the start there is now no box, if it moved more than its size.
        let (s0, s1) = (&track.states[0], &track.states[last]);
        if (s0.x - s1.x).hypot(s0.y - s1.y) > 10.0 {
            let frame = animation.draw(last);
            let p = frame.pixel(pixels[0].0 as u32, pixels[0].1 as u32).unwrap();
            assert_ne!([p.red(), p.green(), p.blue()], rgb(palette::VEHICLE));
        }
        checked += 1;
    }
    assert!(checked > 0);
}

#[test]
fn predictions_go_side_by_side_and_the_bytes_are_the_same_each_time() {
    let dir = tempfile::tempdir().unwrap();
    let data = synth(&dir.path().join("data"), 1, 3);
    let cv = cv_predictions(&data, &dir.path().join("constant-velocity.jsonl"));
    let copy = dir.path().join("again.jsonl");
    std::fs::copy(&cv, &copy).unwrap();
    let run = |out: &str, format: &str| {
        let out = dir.path().join(out);
        ok(&recoat(&[
            "animate",
            &data,
            "--out",
            out.to_str().unwrap(),
            "--predictions",
            &cv,
            copy.to_str().unwrap(),
            "--size",
            "128",
            "--format",
            format,
        ]));
        std::fs::read(&files_in(&out)[0]).unwrap()
    };
    let a = run("a", "gif");
    assert_eq!(a, run("b", "gif"), "same input, same bytes");
    let decoder = gif::DecodeOptions::new().read_info(&a[..]).unwrap();
    assert_eq!(
        (decoder.width(), decoder.height()),
        (256, 128),
        "two panels"
    );
    // APNG: a frame per step, also the same each time.
    let apng = run("c", "apng");
    assert_eq!(apng, run("d", "apng"));
    let reader = png::Decoder::new(std::io::Cursor::new(&apng))
        .read_info()
        .unwrap();
    let info = reader.info();
    assert_eq!((info.width, info.height), (256, 128));
    assert_eq!(info.animation_control.unwrap().num_frames, 91);
}

#[test]
fn joint_predictions_are_drawn_and_shown_in_the_page() {
    let dir = tempfile::tempdir().unwrap();
    let data = synth(&dir.path().join("data"), 1, 8);
    let scenario = common::read_all(&common::first_file(Path::new(&data))).remove(0);
    let pair: Vec<&recoat::womd::Track> = scenario.predicted_tracks().map(|(_, t)| t).collect();
    assert!(
        pair.len() >= 2,
        "the synthetic scenario predicts two tracks"
    );
    let now = scenario.current_time_index;
    let straight = |t: &recoat::womd::Track, turn: f32| -> Vec<[f32; 2]> {
        let s = t.states[now];
        (1..=16)
            .map(|k| {
                let d = k as f32 * 0.5;
                [s.x as f32 + d * s.vx, s.y as f32 + d * s.vy + turn * d]
            })
            .collect()
    };
    let joint = InteractionPrediction {
        scenario_id: scenario.id.clone(),
        track_ids: vec![pair[0].id, pair[1].id],
        agent_types: vec![pair[0].agent_type, pair[1].agent_type],
        trajectories: (0..6)
            .map(|m| vec![straight(pair[0], m as f32), straight(pair[1], -(m as f32))])
            .collect(),
        probabilities: vec![0.4, 0.2, 0.15, 0.1, 0.1, 0.05],
    };
    let path = dir.path().join("joint.jsonl");
    write_jsonl(&mut std::fs::File::create(&path).unwrap(), &[joint]).unwrap();
    let p = path.to_str().unwrap();
    let out = dir.path().join("gif");
    let args = [
        "animate",
        &data,
        "--out",
        out.to_str().unwrap(),
        "--predictions",
        p,
    ];
    ok(&recoat(&[&args[..], &["--size", "200"]].concat()));
    let (_, _, frames) = gif_frames(&files_in(&out)[0]);
    // From the current step on, both agents' first mode is drawn in the first mode's colour.
    let first_mode = rgb(palette::MODES[0]);
    let count = |f: &[u8]| f.chunks_exact(4).filter(|p| p[..3] == first_mode).count();
    // Before the current step, only the legend's swatch has it.
    let legend = count(&frames[0]);
    assert!(count(&frames[now + 30]) > legend + 20);
    let html = dir.path().join("page.html");
    let args = [
        "view",
        &data,
        "--html",
        html.to_str().unwrap(),
        "--predictions",
        p,
    ];
    ok(&recoat(&args));
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(page.contains("\"joint\":true"));
    assert!(!page.contains("__RECOAT_DATA__"));
}

#[test]
fn bad_input_is_refused_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let data = synth(&dir.path().join("data"), 1, 1);
    let other = synth(&dir.path().join("other"), 1, 2);
    let foreign = cv_predictions(&other, &dir.path().join("other.jsonl"));
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    let html = dir.path().join("p.html");
    let html = html.to_str().unwrap();
    let cases: [(Vec<&str>, &str); 5] = [
        (
            vec!["animate", &data, "--out", out, "--scenario", "nope"],
            "no scenario \"nope\"",
        ),
        (
            vec!["view", &data, "--html", html, "--scenario", "nope"],
            "no scenario \"nope\"",
        ),
        (
            vec!["animate", &data, "--out", out, "--predictions", &foreign],
            "another scenario set",
        ),
        (
            vec!["view", &data, "--html", html, "--predictions", &foreign],
            "another scenario set",
        ),
        (
            vec![
                "animate",
                &data,
                "--out",
                out,
                "--predictions",
                "/nonexistent.jsonl",
            ],
            "/nonexistent.jsonl",
        ),
    ];
    for (args, expected) in cases {
        let o = recoat(&args);
        let e = stderr(&o);
        assert!(!o.status.success(), "{args:?}");
        assert_eq!(e.trim().lines().count(), 1, "{args:?}: {e}");
        assert!(
            e.contains(expected) && !e.contains("panicked"),
            "{args:?}: {e}"
        );
    }
    assert!(!Path::new(html).exists());
}

#[test]
fn the_real_samples_animate_and_view_with_and_without_predictions() {
    let dir = tempfile::tempdir().unwrap();
    for name in [
        "motion_data_one_scenario.tfrecord",
        "motion_data_one_example.tfrecord",
    ] {
        let Some(file) = shared_file(name) else {
            continue;
        };
        let file = file.to_str().unwrap().to_string();
        let p = cv_predictions(&file, &dir.path().join(format!("{name}.jsonl")));
        let scenario = common::read_all(Path::new(&file)).remove(0);
        for (k, extra) in [vec![], vec!["--predictions", p.as_str()]]
            .iter()
            .enumerate()
        {
            let out = dir.path().join(format!("{name}-{k}"));
            let args = [
                "animate",
                &file,
                "--out",
                out.to_str().unwrap(),
                "--size",
                "200",
            ];
            ok(&recoat(&[&args[..], extra].concat()));
            let (w, _, frames) = gif_frames(&files_in(&out)[0]);
            assert_eq!((w, frames.len()), (200, scenario.num_steps()));
            let html = dir.path().join(format!("{name}-{k}.html"));
            let args = ["view", &file, "--html", html.to_str().unwrap()];
            ok(&recoat(&[&args[..], extra].concat()));
            let page = std::fs::read_to_string(&html).unwrap();
            assert!(page.contains(&scenario.id));
        }
    }
}
