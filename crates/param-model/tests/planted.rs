//! Training must recover relations planted in synthetic LLD windows (see `common`).

mod common;

use ggflow_param_model::{train, Split, TrainConfig};

#[test]
fn recovers_planted_relations() {
    let set = common::planted_set(300, 7, 1);
    let cfg = TrainConfig {
        epochs: 30,
        learning_rate: 3e-3,
        frame_pool: 10,
        split: Split::Random { fraction: 0.2 },
        seed: 3,
        ..TrainConfig::default()
    };
    let (_, rep) = train(&set, &cfg).expect("train");
    println!("{}", serde_json::to_string_pretty(&rep).unwrap_or_default());
    println!(
        "planted: {} train / {} held out, {} epochs in {:.1} s ({:.2} s/epoch)",
        rep.train_examples,
        rep.heldout_examples,
        rep.epochs,
        rep.seconds,
        rep.seconds / rep.epochs as f64
    );
    assert_eq!(rep.train_examples + rep.validation_examples + rep.heldout_examples, 300);
    assert_eq!(rep.heldout_examples, 60);
    assert_eq!(rep.validation_examples, 24);
    println!("best epoch {} of {}", rep.best_epoch, rep.epochs);
    for p in &rep.params {
        println!(
            "{:>5} {:<20} model {:.3}  random {:.3}  length {:.3}  constant {:.3}  red. vs random {:>6.1} %  vs length {:>6.1} %  vs constant {:>6.1} %",
            p.hand,
            p.param,
            p.model_mae.unwrap_or(f64::NAN),
            p.random_mae.unwrap_or(f64::NAN),
            p.length_mae.unwrap_or(f64::NAN),
            p.constant_mae.unwrap_or(f64::NAN),
            p.reduction_vs_random_pct.unwrap_or(f64::NAN),
            p.reduction_vs_length_pct.unwrap_or(f64::NAN),
            p.reduction_vs_constant_pct.unwrap_or(f64::NAN),
        );
    }
    let red = |param: &str, hand: &str| rep.get(param, hand).and_then(|p| p.reduction_vs_random_pct).expect("figure");
    for hand in ["left", "right"] {
        // speech-driven plants: far better than random sampling
        assert!(red("velocity", hand) > 60.0, "{hand} velocity {}", red("velocity", hand));
        assert!(red("hand_opening", hand) > 60.0, "{hand} hand opening {}", red("hand_opening", hand));
        // the duration plant, which the network sees only as the window length; the
        // length-only line fits it exactly
        assert!(red("path_length", hand) > 40.0, "{hand} path length {}", red("path_length", hand));
        let lm = rep.get("path_length", hand).and_then(|p| p.length_mae).expect("length");
        assert!(lm < 0.02, "length-only error on a pure duration plant: {lm}");
        // noise: about what a constant gets. Random sampling is beaten by 25 % by the median
        // of uniform targets, so "no relation" reads 0–25 % against random sampling and ≤ 0 %
        // against the constant (the model's outputs for noise still wobble with the shared
        // features: it loses 0–20 % to the constant on 216 examples).
        for noise in ["initial_acceleration", "major_axis_length", "arm_swivel"] {
            let p = rep.get(noise, hand).expect("noise");
            let vc = p.reduction_vs_constant_pct.expect("constant");
            let vr = p.reduction_vs_random_pct.expect("random");
            assert!((-10.0..30.0).contains(&vr), "{hand} {noise}: {vr} % vs random");
            assert!((-30.0..10.0).contains(&vc), "{hand} {noise}: {vc} % vs constant");
        }
    }
    // missing values: the left hand opening has fewer examples than the right
    let (l, r) = (rep.get("hand_opening", "left").expect("l"), rep.get("hand_opening", "right").expect("r"));
    assert_eq!(l.train + l.heldout, 240);
    assert_eq!(r.train + r.heldout, 300);
}
