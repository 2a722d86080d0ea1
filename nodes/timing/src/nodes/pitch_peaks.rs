//! `pitch_peaks`: peaks of an F0 column picked with `scipy.signal.find_peaks` semantics. The
//! prominence is either given or calibrated on the whole track to a target gesture rate, so the
//! node decides at the end of its input (offline).

use ggflow_core::{
    BuildContext, ElementType, Emitter, Item, Micros, Node, NodeError, NodeKind, Payload,
    PitchPeak, PortSpec, Ports, Rate, END,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::find_peaks::{find_peaks, PeakOptions};
use crate::slots::{calibrate_prominence_with, DEFAULT_GESTURE_RATE_PER_S};

#[derive(Debug, Clone, Serialize, Deserialize, JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PitchPeaksParams {
    /// Feature column holding the contour (0 = unvoiced, kept as 0 as in the reference).
    pub column: String,
    /// Minimum peak height (scipy `height`); none by default.
    pub height: Option<f64>,
    /// Minimum prominence (scipy `prominence`); when absent it is calibrated so that the peak
    /// rate matches `target_rate_per_s`.
    pub prominence: Option<f64>,
    /// Minimum distance between peaks in frames (scipy `distance`, at least 1); none by default.
    #[schemars(range(min = 1.0))]
    pub distance: Option<f64>,
    /// Window for the prominence in frames (scipy `wlen`, above 1); none by default.
    pub wlen: Option<f64>,
    /// Peaks per second aimed at when `prominence` is absent (default one per 1.5 s).
    #[schemars(range(min = 0.001, max = 100.0))]
    pub target_rate_per_s: f64,
}

impl Default for PitchPeaksParams {
    fn default() -> Self {
        PitchPeaksParams {
            column: "F0_Hz".to_string(),
            height: None,
            prominence: None,
            distance: None,
            wlen: None,
            target_rate_per_s: DEFAULT_GESTURE_RATE_PER_S,
        }
    }
}

pub struct PitchPeaksNode {
    params: PitchPeaksParams,
    times: Vec<Micros>,
    values: Vec<f64>,
}

impl PitchPeaksNode {
    fn options(&self) -> PeakOptions {
        PitchPeaksNode::options_of(&self.params)
    }
}

impl NodeKind for PitchPeaksNode {
    type Params = PitchPeaksParams;
    const KIND: &'static str = "pitch_peaks";
    const DOC: &'static str =
        "Peaks of an F0 column (scipy find_peaks semantics); prominence given or calibrated to a gesture rate; decides at the end of the input.";

    fn ports(_: &Self::Params) -> Ports {
        Ports {
            inputs: vec![PortSpec::new(
                "features",
                ElementType::Features,
                Rate::AsInput,
                "frames with the F0 column",
            )],
            outputs: vec![PortSpec::new(
                "peaks",
                ElementType::PitchPeaks,
                Rate::Irregular,
                "one element per peak, at its frame time",
            )],
        }
    }

    fn latency(_: &Self::Params) -> Micros {
        END
    }

    fn check(params: &Self::Params) -> Vec<(&'static str, String)> {
        let mut errors = Vec::new();
        if let Err(e) = PitchPeaksNode::options_of(params).validate() {
            let field = match e {
                crate::find_peaks::PeakError::Distance(_) => "distance",
                crate::find_peaks::PeakError::Wlen(_) => "wlen",
            };
            errors.push((field, e.to_string()));
        }
        if params.column.is_empty() {
            errors.push(("column", "must name a feature column".to_string()));
        }
        if !(params.target_rate_per_s.is_finite() && params.target_rate_per_s > 0.0) {
            errors.push(("target_rate_per_s", "must be > 0".to_string()));
        }
        errors
    }

    fn build(params: Self::Params, _: &BuildContext) -> Result<Self, NodeError> {
        PitchPeaksNode::options_of(&params)
            .validate()
            .map_err(NodeError::other)?;
        Ok(PitchPeaksNode {
            params,
            times: Vec::new(),
            values: Vec::new(),
        })
    }
}

impl PitchPeaksNode {
    fn options_of(p: &PitchPeaksParams) -> PeakOptions {
        PeakOptions {
            height: p.height,
            prominence: p.prominence,
            distance: p.distance,
            wlen: p.wlen,
        }
    }
}

impl Node for PitchPeaksNode {
    fn on_item(&mut self, _: usize, item: Item, _: &mut Emitter) -> Result<(), NodeError> {
        let Payload::Features(frame) = &item.payload else {
            return Ok(());
        };
        let Some(v) = frame.get(&self.params.column) else {
            return Err(NodeError::input(format!(
                "pitch_peaks: no feature column `{}` (columns: {})",
                self.params.column,
                frame.columns.join(", ")
            )));
        };
        self.times.push(item.time);
        self.values.push(f64::from(v));
        Ok(())
    }

    fn finish(&mut self, out: &mut Emitter) -> Result<(), NodeError> {
        if self.values.len() < 3 {
            return Ok(());
        }
        let mut opts = self.options();
        if opts.prominence.is_none() {
            let (first, last) = (self.times[0], self.times[self.times.len() - 1]);
            if last <= first {
                return Err(NodeError::input("pitch_peaks: frame times do not advance"));
            }
            let fps = (self.times.len() - 1) as f64 / ((last - first) as f64 / 1e6);
            let p =
                calibrate_prominence_with(&self.values, fps, self.params.target_rate_per_s, &opts)
                    .map_err(NodeError::other)?;
            opts.prominence = Some(p);
        }
        for peak in find_peaks(&self.values, &opts) {
            let (Some(&time), Some(&value)) =
                (self.times.get(peak.index), self.values.get(peak.index))
            else {
                continue;
            };
            out.emit(
                0,
                time,
                PitchPeak {
                    value: value as f32,
                    prominence: peak.prominence as f32,
                },
            );
        }
        Ok(())
    }

    fn output_frontier(&self, _: Micros) -> Option<Micros> {
        Some(0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ggflow_core::FeatureFrame;
    use std::sync::Arc;

    fn run(params: PitchPeaksParams, xs: &[f32]) -> Result<Vec<Item>, NodeError> {
        let mut node = PitchPeaksNode::build(params, &BuildContext::default())?;
        let mut out = Emitter::new(vec![ElementType::PitchPeaks]);
        let columns: Arc<[String]> = Arc::from(vec!["x".to_string(), "F0_Hz".to_string()]);
        for (k, &v) in xs.iter().enumerate() {
            let frame = FeatureFrame {
                columns: Arc::clone(&columns),
                values: vec![0.0, v],
            };
            node.on_item(0, Item::new(k as Micros * 10_000, frame), &mut out)?;
        }
        node.finish(&mut out)?;
        let mut items = Vec::new();
        out.take(0, &mut items)?;
        Ok(items)
    }

    #[test]
    fn emits_peaks_at_frame_times() {
        let xs = [0., 100., 0., 150., 150., 0., 120., 0.];
        let p = PitchPeaksParams {
            prominence: Some(110.0),
            ..Default::default()
        };
        let items = run(p, &xs).unwrap();
        let times: Vec<Micros> = items.iter().map(|i| i.time).collect();
        assert_eq!(times, vec![30_000, 60_000]);
        let Payload::PitchPeak(pk) = &items[0].payload else {
            panic!("type")
        };
        assert_eq!((pk.value, pk.prominence), (150.0, 150.0));
    }

    #[test]
    fn calibrates_without_prominence() {
        // 10 s at 100 fps, peaks of prominence 1..=10 once a second; 0.5/s -> 5 peaks.
        let mut xs = vec![0.0f32; 1000];
        for k in 0..10 {
            xs[50 + 100 * k] = (k + 1) as f32;
        }
        let p = PitchPeaksParams {
            target_rate_per_s: 0.5,
            ..Default::default()
        };
        assert_eq!(run(p, &xs).unwrap().len(), 5);
    }

    #[test]
    fn missing_column_and_bad_options_are_errors() {
        let p = PitchPeaksParams {
            column: "nope".into(),
            ..Default::default()
        };
        assert!(matches!(run(p, &[0., 1., 0.]), Err(NodeError::Input(_))));
        let p = PitchPeaksParams {
            distance: Some(0.5),
            ..Default::default()
        };
        assert_eq!(PitchPeaksNode::check(&p).len(), 1);
        assert!(run(p, &[0., 1., 0.]).is_err());
    }
}
