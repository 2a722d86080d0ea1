//! Learned gesture-parameter predictor: speech → the five gesture parameters per hand
//! (thesis §6.3, Fig. 6.1).
//!
//! ## What it computes
//! Per gesture stroke the input is the sequence of GeMAPS low-level descriptors (10 ms frames,
//! columns named as openSMILE names them) over the stroke ±1 s, at most 5.5 s; the output is
//! twelve numbers in 0–1: [`PARAM_NAMES`](ggflow_motion::params::PARAM_NAMES) (velocity,
//! initial_acceleration, path_length, major_axis_length, arm_swivel, hand_opening) for the
//! left hand, then the same for the right hand, normalised by the training database's
//! ranges ([`ParamModel::denormalize`] turns them back into units).
//!
//! ## The network (Fig. 6.1)
//! input standardisation → dense 64 (linear) → bidirectional LSTM 64 (25 % dropout on its
//! input, one mask per sequence as in Keras) → batch norm → 25 % dropout → dense 12 → sigmoid;
//! masked MSE loss; Adam (lr 1e-3), batch 32, 70 epochs by default.
//! * The first batch norm is a fixed standardisation with the training frames' mean and
//!   standard deviation (stored in the model): that is a batch norm at inference, with its
//!   affine part folded into the dense layer that follows.
//! * The second batch norm uses batch statistics in training; its population statistics are
//!   computed exactly over the training examples after training (an exponential average
//!   over the few hundred steps of a small corpus would still remember the untrained net).
//! * **Masking instead of zero padding.** The thesis pads every window to 5.5 s and runs the
//!   LSTM over the padding. Here the LSTM stops at each example's last frame (the backward
//!   direction starts there), so a result does not depend on the padding and a batch runs
//!   only as many steps as its longest window (~3 s instead of 5.5 s). The padding used to
//!   tell the thesis' network the segment length, so an input channel with the step's
//!   position in the window ([`TrainConfig::position_channel`], on by default) gives it back;
//!   with only the planted duration relation to learn it lowered the held-out error from
//!   0.068 to 0.055 (the LSTM can also count steps, less well).
//! * **Frame pooling.** [`TrainConfig::frame_pool`] (default 5) averages five 10 ms frames
//!   into one 50 ms LSTM step. Backpropagation through time on 2 CPU cores is the whole
//!   cost, and it grows faster than the step count: 300 strokes took 47 s per epoch at
//!   10 ms steps and 3.2 s at 50 ms (so 70 epochs: 55 min against 4 min). 50 ms still
//!   resolves syllables (~200 ms); `_nz` columns (0 when unvoiced) are averaged with their
//!   zeros. `frame_pool: 1` is the thesis' input exactly.
//! * **Epoch choice.** [`TrainConfig::validation_fraction`] (default 10 % of the training
//!   split) scores every epoch; the best epoch's weights are kept. The thesis reports "best
//!   performance after 70 / 140 epochs", i.e. it chose epochs too.
//!
//! ## One multi-output model, not one model per parameter
//! The thesis trained one network per parameter (one or two outputs each). This crate trains
//! **one network with twelve outputs** and a masked loss (a missing value — e.g. no hand
//! opening on a skeleton without fingers, or no arm swivel on a stroke whose arm hangs — has
//! weight 0 and neither helps nor hurts). Why: training cost is the LSTM, and it is the same
//! for 1 or 12 outputs, so six models cost six times as long (70–140 epochs each in the
//! thesis; ~25 min instead of ~4 min for 300 strokes here) for one file and one forward pass
//! per stroke at run time instead of six. The price: one epoch is chosen for all outputs, and
//! the shared features let outputs that speech does not predict wobble with those it does
//! (on the planted corpus the noise outputs lost 1–17 % to a constant; a per-parameter model
//! would regress them to the mean more cleanly).
//!
//! ## Evaluation ([`TrainReport`])
//! On the held-out split (random 5 % as in the thesis, or whole takes: [`Split`]), per
//! parameter and hand: the model's mean (and median) absolute error; the **random-sampling**
//! baseline of Table 6.2 (predict a true training value drawn at random; its expected error is
//! computed exactly as the mean over all training values, not by one draw); a **length-only**
//! least-squares line of the target on stroke duration (the thesis' speech-length control);
//! and a **constant** (training median). The thesis' measure is the error reduction in %
//! against random sampling. Note how weak that baseline is: a constant at the median beats
//! random sampling by 25 % on uniform targets and by 29 % on Gaussian ones — about the
//! 27–37 % of Table 6.2 for everything but path length — so the reduction against the
//! constant is the figure that shows whether speech helps.
//!
//! ## Measured (2 shared cores, load average 2.5–3.5 from other jobs)
//! * **Planted relations** (`tests/planted.rs`, synthetic LLD windows: 300 strokes of
//!   0.3–1.5 s; velocity = mean loudness, hand opening = F0 range, path length = stroke
//!   duration, the other three parameters uniform noise; 240 train (216 fit + 24 validation)
//!   / 60 held out, 30 epochs at 100 ms steps, lr 3e-3: 18–36 s). Held-out reduction vs random
//!   sampling, left / right: velocity 87 / 85 %, hand opening 76 / 79 %, path length
//!   60 / 63 % (the length-only line is exact there: error 0.000), noise 9–24 % (vs the
//!   constant −17 … −1 %).
//! * **Real take** (ZeroEGGS 067_Speech_2, 68.8 s, 38 kinematic strokes; 27 fit / 3
//!   validation / 8 held out; 70 epochs, 50 ms steps, batch 8: 32 s). Reduction vs random
//!   sampling, left / right: velocity 30 / 8 %, initial acceleration 2 / 7 %, path length
//!   19 / −12 %, major axis 36 / 25 %, arm swivel 9 / 39 %, hand opening −13 / 2 %. Against
//!   the constant and against the length-only line it is better on one slot each (right
//!   major axis +5 %, left major axis +1 %) and worse on the other eleven. Eight
//!   held-out strokes and 27 training strokes say nothing about speech → gesture; they show
//!   the pipeline runs end to end. Reproduce with
//!   `cargo run --release -p ggflow-param-model --example real_take -- --epochs 70`
//!   (`GGFLOW_DATA` or `--data` points at the shared data folder).
//! * **Speed** (`examples/speed.rs`, synthetic windows of 2.3–3.5 s, default network):
//!   300 strokes 3.2 s/epoch at 50 ms steps (70 epochs ≈ 4 min), 47 s/epoch at 10 ms steps;
//!   500 strokes 6.7 s/epoch at 50 ms (70 epochs ≈ 8 min). LLDs of the 68.8 s WAV and its
//!   38 windows: 0.3 s.
//!
//! ## Files
//! [`ParamModel::save`] writes one safetensors file: the weights, the batch-norm population
//! statistics, the feature mean / standard deviation, and metadata `format`
//! (`ggflow-param-model`), `version` (`1`), `columns`, `ranges`, `config` and a `checksum`
//! (FNV-1a over metadata and tensors). A foreign safetensors file, another version, a
//! checksum mismatch or a wrong shape is a [`ModelError::ModelFile`] naming the file.
//!
//! ## Columns
//! The model stores the columns it was trained on and [`ParamModel::predict`] picks them by
//! name, so a model trained on the 18 GeMAPSv01b columns runs on eGeMAPSv02 frames (25
//! columns, a superset); a missing column is a [`ModelError::MissingColumn`].
//! [`training_set_from_db`] computes the LLDs in-process with
//! `ggflow_features::dsp::gemaps::compute_features`, the DSP behind
//! `ggflow features IN.wav --set gemaps`, on the WAV decoded and resampled to 16 kHz.

mod data;
mod error;
mod model;
mod net;

pub use data::{slot_name, training_set_from_db, Example, LldSet, TrainingSet, WindowOptions, FRAME_S, OUTPUTS};
pub use error::{ModelError, Result};
pub use model::{output_names, train, ParamModel, ParamReport, Split, TrainConfig, TrainReport};
