//! openSMILE's 3-frame moving averages, streaming: a frame is final once its successor is known.

/// Which average.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sma3 {
    /// `_sma3`: centred mean of the frames that exist (edges average two).
    All,
    /// `_sma3nz`: a zero stays zero; otherwise the mean of the non-zero values among the three.
    NonZero,
}

/// Holds the last two raw frames; `push` returns the smoothed previous frame.
pub struct Smoother {
    kind: Sma3,
    prev: Option<Vec<f32>>,
    current: Option<Vec<f32>>,
}

impl Smoother {
    pub fn new(kind: Sma3) -> Self {
        Smoother { kind, prev: None, current: None }
    }

    /// One smoothed value from a value and its neighbours (where they exist).
    fn value(&self, before: Option<f32>, v: f32, after: Option<f32>) -> f32 {
        if self.kind == Sma3::NonZero && v == 0.0 {
            return 0.0;
        }
        let mut sum = v;
        let mut n = 1.0f32;
        for s in [before, after].into_iter().flatten() {
            if self.kind == Sma3::All || s != 0.0 {
                sum += s;
                n += 1.0;
            }
        }
        sum / n
    }

    fn smooth(&self, before: Option<&[f32]>, x: &[f32], after: Option<&[f32]>) -> Vec<f32> {
        let at = |side: Option<&[f32]>, c: usize| side.and_then(|s| s.get(c).copied());
        x.iter().enumerate().map(|(c, &v)| self.value(at(before, c), v, at(after, c))).collect()
    }

    /// Adds a raw frame; returns the smoothed frame before it, once that is final.
    pub fn push(&mut self, frame: Vec<f32>) -> Option<Vec<f32>> {
        let out = match (self.prev.take(), &self.current) {
            // Each smoothed value reads only its own column, so it can overwrite the frame
            // before it, which is not needed afterwards: no allocation per frame.
            (Some(mut before), Some(cur)) if before.len() == cur.len() && frame.len() == cur.len() => {
                for ((b, &v), &a) in before.iter_mut().zip(cur).zip(&frame) {
                    *b = self.value(Some(*b), v, Some(a));
                }
                Some(before)
            }
            (before, Some(cur)) => Some(self.smooth(before.as_deref(), cur, Some(&frame))),
            (_, None) => None,
        };
        self.prev = self.current.take();
        self.current = Some(frame);
        out
    }

    /// The end: the last frame, smoothed with its predecessor only.
    pub fn finish(&mut self) -> Option<Vec<f32>> {
        let out = self.current.as_ref().map(|cur| self.smooth(self.prev.as_deref(), cur, None));
        self.prev = None;
        self.current = None;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(kind: Sma3, x: &[f32]) -> Vec<f32> {
        let mut s = Smoother::new(kind);
        let mut out: Vec<f32> = x.iter().filter_map(|&v| s.push(vec![v])).map(|v| v[0]).collect();
        out.extend(s.finish().map(|v| v[0]));
        out
    }

    #[test]
    fn matches_the_whole_signal_definitions() {
        let x = [1.0, 0.0, 3.0, 5.0, 0.0, 7.0];
        let mut expected = vec![0.0; x.len()];
        crate::dsp::voice::sma3nz(&x, &mut expected);
        assert_eq!(run(Sma3::NonZero, &x), expected);
        assert_eq!(run(Sma3::All, &x), crate::dsp::gemaps::sma3(&x));
    }
}
