use super::saver::LastSaver;
use crate::config::TrainConfig;
use crate::config::tests::{BAD_VALUES, spoilt, tiny};

/// A config built in code, not read from a file, is validated by training itself, before it
/// writes anything.
#[test]
fn every_bad_value_is_refused_naming_its_key_and_no_run_folder_is_written() {
    let dir = tempfile::tempdir().unwrap();
    for (i, &(key, value)) in BAD_VALUES.iter().enumerate() {
        let mut config: TrainConfig = toml::from_str(&spoilt(key, value).to_string()).unwrap();
        if key != "training.out" {
            config.training.out = dir.path().join(format!("run{i}"));
        }
        let err = super::train(&config).unwrap_err().to_string();
        assert!(err.contains(&format!("`{key}`")), "{key} = {value}: {err}");
        assert!(
            !config.training.out.exists(),
            "{key}: a run folder was written"
        );
    }
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn a_mid_epoch_checkpoint_is_due_at_multiples_of_the_steps_and_after_the_minutes() {
    let mut t = tiny().training;
    assert_eq!(t.checkpoint_every_minutes, 30.0);
    t.checkpoint_every_steps = Some(5);
    let saver = LastSaver::new(&t, 100);
    let due: Vec<usize> = (1..=20).filter(|&s| saver.due(s).is_some()).collect();
    assert_eq!(due, [5, 10, 15, 20]);
    assert_eq!(saver.due(5).as_deref(), Some("scheduled, every 5 steps"));
    // 0.6 s.
    t.checkpoint_every_steps = None;
    t.checkpoint_every_minutes = 0.01;
    let saver = LastSaver::new(&t, 100);
    assert_eq!(saver.due(1), None);
    std::thread::sleep(std::time::Duration::from_millis(650));
    assert_eq!(saver.due(1).as_deref(), Some("scheduled, every 0.01 min"));
}

#[test]
fn each_criterion_ranks_validations_its_own_way() {
    use super::Validation;
    use crate::config::BestBy;
    use crate::metrics::MetricValues;
    let validation = |map, object_weighted_map, min_ade| Validation {
        metrics: MetricValues {
            map,
            min_ade,
            ..MetricValues::ABSENT
        },
        object_weighted_map,
    };
    // A lucky rare bucket: higher mAP, lower mAP by objects, worse minADE.
    let lucky = validation(0.15, 0.01, 5.6);
    let steady = validation(0.07, 0.13, 1.7);
    assert!(lucky.improves_on(Some(steady.metrics.map), BestBy::Map));
    assert!(!steady.improves_on(Some(lucky.metrics.map), BestBy::Map));
    assert!(steady.improves_on(Some(lucky.object_weighted_map), BestBy::ObjectWeightedMap));
    assert!(!lucky.improves_on(Some(steady.object_weighted_map), BestBy::ObjectWeightedMap));
    assert!(steady.improves_on(Some(lucky.metrics.min_ade), BestBy::MinAde));
    assert!(!lucky.improves_on(Some(steady.metrics.min_ade), BestBy::MinAde));
    // An equal figure is no improvement; the first validation always is one.
    assert!(!steady.improves_on(Some(0.13), BestBy::ObjectWeightedMap));
    assert!(lucky.improves_on(None, BestBy::MinAde));
}

#[test]
fn a_best_figure_of_another_criterion_does_not_count() {
    use super::validation::best_so_far;
    use crate::checkpoint::Progress;
    use crate::config::BestBy;
    let weighted = Progress {
        best_validation: Some(0.15),
        best_by: Some(BestBy::ObjectWeightedMap),
        ..Progress::default()
    };
    assert_eq!(
        best_so_far(&weighted, BestBy::ObjectWeightedMap),
        Some(0.15)
    );
    assert_eq!(best_so_far(&weighted, BestBy::MinAde), None);
    // A run saved before `training.best_by` ranked by plain mAP (as `best_map`).
    let old: Progress = serde_json::from_str(
        r#"{"epoch":2,"step_in_epoch":0,"global_step":8,"best_map":0.15,"finished":false}"#,
    )
    .unwrap();
    assert_eq!((old.best_validation, old.best_by), (Some(0.15), None));
    assert_eq!(best_so_far(&old, BestBy::Map), Some(0.15));
    assert_eq!(best_so_far(&old, BestBy::ObjectWeightedMap), None);
}

/// A resume trims the logs to its checkpoint: the epochs and steps before it stay, those after
/// it and a line a kill cut short go, whatever the number of columns the logs have.
#[test]
fn trimming_the_logs_keeps_what_the_checkpoint_covers() {
    let dir = tempfile::tempdir().unwrap();
    let epochs = "epoch,steps,learning_rate,train_loss,train_trajectory_loss,train_score_loss,\
                  samples_per_s,data_wait_share,val_min_ade,val_min_fde,val_miss_rate,val_map,\
                  val_object_weighted_map\n\
                  0,2,0.001,9,8,1,50,0,4,5,0.5,0.1,0.1\n\
                  1,2,0.001,8,7,1,50,0,3,4,0.5,0.2,0.2\n\
                  2,2,0.001,7,6,1,50,0,2,3,0.5,0.3,0.3\n\
                  3,2,0.0";
    std::fs::write(dir.path().join("log.csv"), epochs).unwrap();
    let steps = "step,epoch,loss,trajectory_loss,score_loss\n0,0,9,8,1\n1,0,9,8,1\n2,1,8,7,1\n\
                 3,1,8,7,1\n4,2,7,6,1\n5,2";
    std::fs::write(dir.path().join("steps.csv"), steps).unwrap();
    let progress = crate::checkpoint::Progress {
        epoch: 2,
        global_step: 4,
        ..Default::default()
    };
    super::log::trim(dir.path(), &progress).unwrap();
    let kept = |name: &str| -> Vec<String> {
        let text = std::fs::read_to_string(dir.path().join(name)).unwrap();
        text.lines().skip(1).map(|l| l[..1].to_owned()).collect()
    };
    assert_eq!(kept("log.csv"), ["0", "1"]);
    assert_eq!(kept("steps.csv"), ["0", "1", "2", "3"]);
}
