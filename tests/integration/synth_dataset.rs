//! The synthetic dataset writer: sharded, reproducible files that read back in order, errors for
//! bad configs and unwritable directories, and all-or-nothing output.

use crate::common::synth_sample::SEED;
use recoat::synth::{SynthConfig, SynthError, generate_scenario, shard_path, write_dataset};
use recoat::womd::{Scenario, ScenarioReader};
use std::collections::HashSet;

#[test]
fn dataset_is_sharded_reproducible_and_reads_back_in_order() {
    let config = SynthConfig {
        scenarios: 7,
        seed: SEED,
        shards: 3,
    };
    let (first, second) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let out = first.path().join("nested/out");
    let paths = write_dataset(&out, &config, None).unwrap();
    assert_eq!(
        paths,
        (0..3).map(|k| shard_path(&out, k, 3)).collect::<Vec<_>>()
    );
    assert!(paths[2].ends_with("synthetic.tfrecord-00002-of-00003"));
    let listed: HashSet<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(
        listed,
        paths.iter().cloned().collect(),
        "only the shards, no temporary files"
    );

    let mut counts = Vec::new();
    let mut index = 0;
    for path in &paths {
        let records: Vec<Scenario> = ScenarioReader::open(path)
            .unwrap()
            .map(|r| r.unwrap().scenario)
            .collect();
        counts.push(records.len());
        for scenario in records {
            assert_eq!(scenario, generate_scenario(SEED, index));
            index += 1;
        }
    }
    assert_eq!(counts, [2, 2, 3]);
    assert_eq!(counts.iter().sum::<usize>(), 7);

    let again = write_dataset(second.path(), &config, None).unwrap();
    for (a, b) in paths.iter().zip(&again) {
        assert_eq!(
            std::fs::read(a).unwrap(),
            std::fs::read(b).unwrap(),
            "{}",
            a.display()
        );
    }
    let other_seed = tempfile::tempdir().unwrap();
    let different = write_dataset(
        other_seed.path(),
        &SynthConfig {
            seed: SEED + 1,
            ..config
        },
        None,
    )
    .unwrap();
    assert_ne!(
        std::fs::read(&paths[0]).unwrap(),
        std::fs::read(&different[0]).unwrap()
    );
}

#[test]
fn bad_configs_and_unwritable_directories_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let config = |scenarios, shards| SynthConfig {
        scenarios,
        seed: 1,
        shards,
    };
    assert!(matches!(
        write_dataset(dir.path(), &config(0, 1), None),
        Err(SynthError::NoScenarios)
    ));
    assert!(matches!(
        write_dataset(dir.path(), &config(3, 0), None),
        Err(SynthError::NoShards)
    ));
    assert!(matches!(
        write_dataset(dir.path(), &config(2, 3), None),
        Err(SynthError::TooManyShards { .. })
    ));
    // A regular file where a directory is needed: fails for every user, root included.
    let file = dir.path().join("plain-file");
    std::fs::write(&file, b"x").unwrap();
    let error = write_dataset(&file.join("out"), &config(2, 1), None).unwrap_err();
    assert!(matches!(error, SynthError::Io { .. }));
    assert!(error.to_string().contains("plain-file"), "{error}");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn a_failed_write_leaves_no_partial_output() {
    let dir = tempfile::tempdir().unwrap();
    // A non-empty directory where the second shard must go makes its rename fail.
    let blocker = shard_path(dir.path(), 1, 2);
    std::fs::create_dir_all(blocker.join("occupied")).unwrap();
    let bar = indicatif::ProgressBar::hidden();
    let error = write_dataset(
        dir.path(),
        &SynthConfig {
            scenarios: 4,
            seed: 9,
            shards: 2,
        },
        Some(&bar),
    )
    .unwrap_err();
    assert!(
        error
            .to_string()
            .contains("synthetic.tfrecord-00001-of-00002"),
        "{error}"
    );
    assert_eq!(bar.position(), 4);
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(
        left,
        [blocker],
        "the first shard and the temporary files are gone"
    );
}
