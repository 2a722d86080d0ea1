//! Training speed on synthetic windows: `cargo run --release -p ggflow-param-model --example
//! speed -- [examples] [epochs] [frame_pool]` (prints seconds per epoch).
use ggflow_param_model::{train, Example, Split, TrainConfig, TrainingSet, OUTPUTS};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let n: usize = a.first().map(|s| s.parse()).transpose()?.unwrap_or(300);
    let epochs: usize = a.get(1).map(|s| s.parse()).transpose()?.unwrap_or(2);
    let pool: usize = a.get(2).map(|s| s.parse()).transpose()?.unwrap_or(1);
    let cols: Vec<String> = (0..18).map(|i| format!("c{i}")).collect();
    let mut set = TrainingSet::new(cols, 550, [Some((0.0, 1.0)); OUTPUTS]);
    let mut rng = ggflow_test_support::Lcg::new(1);
    let mut u = move || rng.uniform_f32();
    for i in 0..n {
        let dur = 0.3 + 1.2 * u() as f64;
        let t = ((dur + 2.0) / 0.01).round() as usize;
        let frames = (0..t * 18).map(|_| u()).collect();
        let targets = std::array::from_fn(|_| u());
        set.push(Example { frames, targets, duration_s: dur, take: i })?;
    }
    let cfg =
        TrainConfig { epochs, frame_pool: pool, split: Split::Random { fraction: 0.05 }, ..TrainConfig::default() };
    let (_, rep) = train(&set, &cfg)?;
    println!(
        "{n} examples ({} train), pool {pool}: {epochs} epochs in {:.2} s = {:.2} s/epoch",
        rep.train_examples,
        rep.seconds,
        rep.seconds / epochs as f64
    );
    Ok(())
}
