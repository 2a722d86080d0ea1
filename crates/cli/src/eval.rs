//! `ggflow eval`: objective measures of generated motion against a real take.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;
use ggflow_eval::{evaluate_with_maps, EvalOptions, EvalReport};

use crate::error::CliError;

#[derive(Args)]
pub struct EvalArgs {
    /// The generated motion (BVH).
    pub generated: PathBuf,
    /// A real take to compare with (BVH; any recognised skeleton).
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// The speech, for beat alignment with its pitch peaks (WAV).
    #[arg(long)]
    pub audio: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// A skeleton map (RON, as in `nodes/motion/skeletons/`) for a take of a skeleton the
    /// built-in maps do not know; tried first.
    #[arg(long, value_name = "FILE")]
    pub skeleton_map: Option<PathBuf>,
}

fn number(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".to_string(), |v| format!("{v:.digits$}"))
}

fn print_table(r: &EvalReport) {
    println!("{:<36} {:>12} {:>12}", "measure", "generated", "reference");
    let rows: [(&str, Option<f64>, Option<f64>, usize); 6] = [
        ("velocity median (m/s)", Some(r.velocity_median), r.reference_velocity_median, 3),
        ("velocity Hellinger", r.velocity_hellinger, None, 3),
        ("mean pose distance (m)", Some(r.mean_pose_distance), r.reference_mean_pose_distance, 3),
        ("gesture rate (/min)", Some(r.gesture_rate), r.reference_gesture_rate, 1),
        ("beat alignment", r.beat_alignment, r.reference_beat_alignment, 3),
        ("beat alignment, chance", r.beat_alignment_chance, r.reference_beat_alignment_chance, 3),
    ];
    for (name, a, b, d) in rows {
        println!("{name:<36} {:>12} {:>12}", number(a, d), number(b, d));
    }
    let groups = [("arms", &r.arms, &r.reference_arms), ("torso+head", &r.torso_head, &r.reference_torso_head)];
    for (group, g, reference) in groups {
        let Some(g) = g else { continue };
        let rf = reference.as_ref();
        let rows: [(&str, Option<f64>, Option<f64>, usize); 8] = [
            ("mean speed (m/s)", Some(g.mean_speed), rf.map(|m| m.mean_speed), 3),
            ("mean acceleration (m/s²)", Some(g.mean_acceleration), rf.map(|m| m.mean_acceleration), 2),
            ("mean jerk (m/s³)", Some(g.mean_jerk), rf.map(|m| m.mean_jerk), 1),
            ("frozen share", Some(g.frozen_share), rf.map(|m| m.frozen_share), 3),
            ("beats /joint/s", Some(g.beat_rate), rf.map(|m| m.beat_rate), 2),
            ("BC", g.bc, rf.and_then(|m| m.bc), 3),
            ("BC chance", g.bc_chance, rf.and_then(|m| m.bc_chance), 3),
            ("BC above chance", g.bc_above_chance, rf.and_then(|m| m.bc_above_chance), 3),
        ];
        for (name, a, b, d) in rows {
            println!("{:<36} {:>12} {:>12}", format!("{group} {name}"), number(a, d), number(b, d));
        }
    }
    let distances = [
        ("arms speed Hellinger", r.arms_speed_hellinger),
        ("arms accel. Hellinger", r.arms_acceleration_hellinger),
        ("torso+head speed Hell.", r.torso_head_speed_hellinger),
        ("torso+head accel. Hell.", r.torso_head_acceleration_hellinger),
    ];
    for (name, v) in distances {
        if v.is_some() {
            println!("{name:<36} {:>12}", number(v, 3));
        }
    }
    for note in &r.notes {
        println!("note: {note}");
    }
}

pub fn eval(args: EvalArgs) -> ExitCode {
    crate::error::exit_code(run(&args))
}

fn run(args: &EvalArgs) -> Result<(), CliError> {
    let maps = crate::phases::skeleton_maps(args.skeleton_map.as_deref())?;
    let options = EvalOptions::default();
    let report =
        evaluate_with_maps(&args.generated, args.reference.as_deref(), args.audio.as_deref(), &options, &maps)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report).map_err(CliError::json("the evaluation report"))?);
    } else {
        print_table(&report);
    }
    Ok(())
}
