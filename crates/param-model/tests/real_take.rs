//! The one paired take of the shared data (ZeroEGGS 067_Speech_2): database from the BVH,
//! GeMAPS from the WAV, a short training run. Skipped, with the reason printed, when the data
//! folder (`GGFLOW_DATA`, default `../shared/data` beside the workspace) is absent. The
//! figures come from ~40 strokes and a few epochs: they show the pipeline runs, not how well
//! speech predicts gestures (`examples/real_take.rs` runs the full 70 epochs).

use ggflow_motion::db::{build_take_file, BuildConfig, Database, TakeInfo};
use ggflow_motion::skeleton::SkeletonMap;
use ggflow_param_model::{train, training_set_from_db, ModelError, Split, TrainConfig, WindowOptions};

#[test]
fn trains_on_the_paired_zeggs_take() {
    let Some(d) = ggflow_test_support::shared_data(&["paired/zeggs-067"]) else { return };
    let dir = d.join("paired/zeggs-067");
    let (bvh, wav) = (dir.join("067_Speech_2_x_1_0.bvh"), dir.join("067_Speech_2_x_1_0.wav"));
    let info = TakeInfo { name: "067_Speech_2_x_1_0".into(), speaker: "zeggs".into() };
    let take = build_take_file(&bvh, &info, &SkeletonMap::builtin(), &BuildConfig::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let db = Database::from_takes([take]);
    let t0 = std::time::Instant::now();
    let set =
        training_set_from_db(&db, &[(0, wav.clone())], &WindowOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    println!("{} strokes, features + windows in {:.1} s", set.len(), t0.elapsed().as_secs_f64());
    assert_eq!(set.len(), db.len());
    assert!(set.len() >= 20, "only {} strokes", set.len());
    assert_eq!(set.columns.len(), 18);
    for (i, ex) in set.examples.iter().enumerate() {
        let frames = ex.num_frames(18);
        let want = ((ex.duration_s + 2.0) / 0.01).round() as usize;
        // clipped only at the take's ends
        assert!(frames <= want + 1 && frames + 101 >= want, "stroke {i}: {frames} frames for {:.2} s", ex.duration_s);
        assert!(ex.targets.iter().filter(|t| !t.is_nan()).all(|t| (0.0..=1.0).contains(t)));
    }
    let cfg =
        TrainConfig { epochs: 3, frame_pool: 10, split: Split::Random { fraction: 0.2 }, ..TrainConfig::default() };
    let (model, rep) = train(&set, &cfg).unwrap_or_else(|e| panic!("{e}"));
    println!("{}", serde_json::to_string_pretty(&rep).unwrap_or_default());
    assert_eq!(rep.train_examples + rep.validation_examples + rep.heldout_examples, set.len());
    assert_eq!(rep.heldout_examples, (0.2 * set.len() as f64).round() as usize);
    assert_eq!(rep.params.len(), 12);
    assert!(rep.epoch_loss.iter().all(|l| l.is_finite()));
    for p in &rep.params {
        if p.heldout == 0 {
            continue;
        }
        for v in [p.model_mae, p.random_mae, p.length_mae, p.constant_mae, p.model_median_ae] {
            let v = v.unwrap_or_else(|| panic!("{}.{}: missing figure", p.hand, p.param));
            assert!(v.is_finite() && (0.0..=1.0).contains(&v), "{}.{}: {v}", p.hand, p.param);
        }
        assert!(p.reduction_vs_random_pct.is_some_and(f64::is_finite));
    }
    // the model runs on eGeMAPS columns of the same WAV
    let eg = training_set_from_db(
        &db,
        &[(0, wav)],
        &WindowOptions { set: ggflow_param_model::LldSet::Egemaps, ..Default::default() },
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let ex = &eg.examples[0];
    let p = model.predict(&eg.columns, &ex.frames, ex.duration_s).unwrap_or_else(|e| panic!("{e}"));
    assert!(p.iter().all(|v| v.is_finite()));
    // a take index the database lacks, and a WAV that is not the take's
    let e = training_set_from_db(&db, &[(3, dir.join("x.wav"))], &WindowOptions::default()).expect_err("take 3");
    assert!(matches!(e, ModelError::Take { take: 3, .. }), "{e}");
    if let Some(w) = ggflow_test_support::wav_files(&d.join("speech/arctic")).into_iter().next() {
        let e = training_set_from_db(&db, &[(0, w)], &WindowOptions::default()).expect_err("mismatched wav");
        assert!(e.to_string().contains("067_Speech_2_x_1_0") && e.to_string().contains("lasts"), "{e}");
    }
}
