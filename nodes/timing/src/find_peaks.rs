//! Peak picking with exactly the semantics of `scipy.signal.find_peaks` for the `height`,
//! `prominence`, `distance` and `wlen` arguments (scipy 1.x, `_peak_finding.py` and
//! `_peak_finding_utils.pyx`).
//!
//! Order of the filters, as in scipy: local maxima (plateaus give their middle sample, rounding
//! down) → `height` → `distance` → prominence (computed with `wlen`) → `prominence`.
//! Comparisons with NaN are false, as in scipy's Cython loops.

use thiserror::Error;

/// Options of [`find_peaks`]; `None` means "no condition" (scipy's `None`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PeakOptions {
    /// Minimum peak height (`x[peak] >= height`).
    pub height: Option<f64>,
    /// Minimum prominence (`prominence(peak) >= prominence`).
    pub prominence: Option<f64>,
    /// Minimum horizontal distance in samples between neighbouring peaks (scipy rounds it up);
    /// must be `>= 1`. Higher peaks win.
    pub distance: Option<f64>,
    /// Window length in samples for the prominence (scipy rounds it up; an even length acts as
    /// the next odd one); must be `> 1`.
    pub wlen: Option<f64>,
}

/// Invalid [`PeakOptions`] (scipy raises `ValueError` for the same cases).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PeakError {
    #[error("`distance` must be greater or equal to 1, got {0}")]
    Distance(f64),
    #[error("`wlen` must be larger than 1, got {0}")]
    Wlen(f64),
}

impl PeakOptions {
    /// Checks the options as scipy does.
    pub fn validate(&self) -> Result<(), PeakError> {
        if let Some(d) = self.distance {
            if d.is_nan() || d < 1.0 {
                return Err(PeakError::Distance(d));
            }
        }
        if let Some(w) = self.wlen {
            if w.is_nan() || w <= 1.0 {
                return Err(PeakError::Wlen(w));
            }
        }
        Ok(())
    }
}

/// One selected peak.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Sample index of the peak (middle of a plateau, rounded down).
    pub index: usize,
    /// `x[index] - max(left_min, right_min)` as in `scipy.signal.peak_prominences`.
    pub prominence: f64,
    /// Index of the lowest point left of the peak (within `wlen`), as scipy's `left_bases`.
    pub left_base: usize,
    /// Index of the lowest point right of the peak (within `wlen`), as scipy's `right_bases`.
    pub right_base: usize,
}

/// [`find_peaks`] that first checks the options ([`PeakOptions::validate`]).
pub fn try_find_peaks(x: &[f64], opts: &PeakOptions) -> Result<Vec<Peak>, PeakError> {
    opts.validate()?;
    Ok(find_peaks(x, opts))
}

/// `scipy.signal.find_peaks(x, height=, prominence=, distance=, wlen=)`, returning the peaks in
/// ascending index order with their prominences and bases (always computed).
///
/// Options that scipy would reject (see [`PeakOptions::validate`]) are not errors here: a
/// `distance` below 1 suppresses nothing and a `wlen` of at most 1 means no window. Use
/// [`try_find_peaks`] to reject them instead.
pub fn find_peaks(x: &[f64], opts: &PeakOptions) -> Vec<Peak> {
    let mut peaks = local_maxima(x);
    if let Some(h) = opts.height {
        peaks.retain(|&p| h <= x[p]);
    }
    if let Some(d) = opts.distance {
        if d >= 1.0 {
            peaks = select_by_distance(x, &peaks, d.ceil() as usize);
        }
    }
    let wlen = match opts.wlen {
        Some(w) if w > 1.0 => Some(w.ceil() as usize),
        _ => None,
    };
    let mut out: Vec<Peak> = peaks.iter().map(|&p| prominence_at(x, p, wlen)).collect();
    if let Some(pmin) = opts.prominence {
        out.retain(|p| pmin <= p.prominence);
    }
    out
}

/// scipy's `_local_maxima_1d`: indices of samples (or plateau middles) strictly higher than
/// both neighbours; the first and last samples are never peaks.
pub fn local_maxima(x: &[f64]) -> Vec<usize> {
    let mut out = Vec::new();
    let n = x.len();
    if n < 3 {
        return out;
    }
    let i_max = n - 1;
    let mut i = 1;
    while i < i_max {
        if x[i - 1] < x[i] {
            let mut ahead = i + 1;
            while ahead < i_max && x[ahead] == x[i] {
                ahead += 1;
            }
            if x[ahead] < x[i] {
                let left = i;
                let right = ahead - 1;
                out.push((left + right) / 2);
                i = ahead;
            }
        }
        i += 1;
    }
    out
}

/// scipy's `_select_by_peak_distance`: peaks are visited from the highest down and each kept
/// peak removes its neighbours closer than `distance` samples.
///
/// Ties: scipy visits equal heights in the order of numpy's `argsort`, which is unstable and
/// CPU-dispatched (SIMD sorts), so its winner among exactly equal peaks inside `distance` is not
/// reproducible across machines. We use a stable order: of equal heights the rightmost is
/// visited first, which is what numpy gives for small peak counts.
fn select_by_distance(x: &[f64], peaks: &[usize], distance: usize) -> Vec<usize> {
    let n = peaks.len();
    let mut order: Vec<usize> = (0..n).collect();
    // Stable ascending sort by height; NaN sorts as the smallest (visited last).
    order.sort_by(|&a, &b| {
        let (ha, hb) = (x[peaks[a]], x[peaks[b]]);
        match (ha.is_nan(), hb.is_nan()) {
            (true, true) => std::cmp::Ordering::Equal,
            (true, false) => std::cmp::Ordering::Less,
            (false, true) => std::cmp::Ordering::Greater,
            _ => ha.partial_cmp(&hb).unwrap_or(std::cmp::Ordering::Equal),
        }
    });
    let mut keep = vec![true; n];
    for &j in order.iter().rev() {
        if !keep[j] {
            continue;
        }
        let mut k = j;
        while k > 0 && peaks[j] - peaks[k - 1] < distance {
            keep[k - 1] = false;
            k -= 1;
        }
        let mut k = j + 1;
        while k < n && peaks[k] - peaks[j] < distance {
            keep[k] = false;
            k += 1;
        }
    }
    peaks.iter().zip(keep).filter(|(_, k)| *k).map(|(&p, _)| p).collect()
}

/// scipy's `_peak_prominences` for one peak (`peak < x.len()`), `wlen` already rounded up.
fn prominence_at(x: &[f64], peak: usize, wlen: Option<usize>) -> Peak {
    prominence_in(|i| x[i], x.len() - 1, peak, wlen.map(|w| w / 2))
}

/// scipy's `_peak_prominences` for one peak of a signal read through `x` (indices `0..=last`,
/// `peak <= last`), the window's half length `half` (`wlen / 2`, integer division, as scipy)
/// or no window. The streaming detector ([`crate::streaming_peaks`]) runs the same loop on its
/// ring buffer, so that its prominences are scipy's to the bit.
pub(crate) fn prominence_in(x: impl Fn(usize) -> f64, last: usize, peak: usize, half: Option<usize>) -> Peak {
    let mut i_min = 0usize;
    let mut i_max = last;
    if let Some(h) = half {
        i_min = peak.saturating_sub(h);
        i_max = i_max.min(peak + h);
    }
    let xp = x(peak);
    // Left base in [i_min, peak].
    let mut left_base = peak;
    let mut left_min = xp;
    let mut i = peak as isize;
    while i >= i_min as isize && x(i as usize) <= xp {
        if x(i as usize) < left_min {
            left_min = x(i as usize);
            left_base = i as usize;
        }
        i -= 1;
    }
    // Right base in [peak, i_max].
    let mut right_base = peak;
    let mut right_min = xp;
    let mut i = peak;
    while i <= i_max && x(i) <= xp {
        if x(i) < right_min {
            right_min = x(i);
            right_base = i;
        }
        i += 1;
    }
    Peak { index: peak, prominence: xp - left_min.max(right_min), left_base, right_base }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn idx(x: &[f64], o: &PeakOptions) -> Vec<usize> {
        find_peaks(x, o).iter().map(|p| p.index).collect()
    }

    #[test]
    fn simple_peaks_and_edges_are_not_peaks() {
        let x = [5.0, 1.0, 3.0, 1.0, 4.0, 2.0, 6.0];
        assert_eq!(idx(&x, &PeakOptions::default()), vec![2, 4]);
        assert!(find_peaks(&[], &PeakOptions::default()).is_empty());
        assert!(find_peaks(&[1.0, 2.0], &PeakOptions::default()).is_empty());
    }

    #[test]
    fn plateaus_give_middle_rounded_down() {
        // plateau of 2 at [2,3] -> 2; plateau of 3 at [6,8] -> 7; plateau of 4 at [11,14] -> 12
        let x = [0., 1., 3., 3., 1., 0., 2., 2., 2., 0., 1., 4., 4., 4., 4., 1.];
        assert_eq!(idx(&x, &PeakOptions::default()), vec![2, 7, 12]);
        // A plateau that runs into the edge, or a shoulder, is not a peak.
        let y = [0., 1., 2., 2., 3., 3.];
        assert!(idx(&y, &PeakOptions::default()).is_empty());
    }

    #[test]
    fn height_is_inclusive_minimum() {
        let x = [0., 2., 0., 3., 0., 1., 0.];
        let o = PeakOptions { height: Some(2.0), ..Default::default() };
        assert_eq!(idx(&x, &o), vec![1, 3]);
    }

    #[test]
    fn prominence_and_bases() {
        let x = [0., 5., 1., 3., 2., 6., 0.];
        let p = find_peaks(&x, &PeakOptions::default());
        assert_eq!(p.len(), 3);
        assert_eq!((p[0].index, p[0].prominence, p[0].left_base, p[0].right_base), (1, 4.0, 0, 2));
        assert_eq!((p[1].index, p[1].prominence, p[1].left_base, p[1].right_base), (3, 1.0, 2, 4));
        assert_eq!((p[2].index, p[2].prominence, p[2].left_base, p[2].right_base), (5, 6.0, 0, 6));
        let o = PeakOptions { prominence: Some(4.0), ..Default::default() };
        assert_eq!(idx(&x, &o), vec![1, 5]);
    }

    #[test]
    fn wlen_limits_the_base_search() {
        // Peak at 5 (value 3); wlen 3 sees only [4,6]: bases 4 and 6, prominence 3 - 2.5.
        let x = [0., 1., 1.5, 1.8, 2., 3., 2.5, 0.];
        let o = PeakOptions { wlen: Some(3.0), ..Default::default() };
        let p = find_peaks(&x, &o);
        assert_eq!((p[0].index, p[0].left_base, p[0].right_base), (5, 4, 6));
        assert!((p[0].prominence - 0.5).abs() < 1e-12);
        // wlen 4 is rounded to the window of 5 samples, [3,7].
        let o = PeakOptions { wlen: Some(4.0), ..Default::default() };
        let p = find_peaks(&x, &o);
        assert_eq!((p[0].left_base, p[0].right_base), (3, 7));
        assert!((p[0].prominence - 1.2).abs() < 1e-12);
        // without a window: the whole signal
        let p = find_peaks(&x, &PeakOptions::default());
        assert_eq!((p[0].left_base, p[0].right_base, p[0].prominence), (0, 7, 3.0));
    }

    #[test]
    fn distance_keeps_higher_peaks() {
        let x = [0., 1., 0., 3., 0., 2., 0., 0., 0., 1., 0.];
        let o = PeakOptions { distance: Some(3.0), ..Default::default() };
        assert_eq!(idx(&x, &o), vec![3, 9]);
        // distance is rounded up: 2.1 -> 3
        let o = PeakOptions { distance: Some(2.1), ..Default::default() };
        assert_eq!(idx(&x, &o), vec![3, 9]);
        let o = PeakOptions { distance: Some(2.0), ..Default::default() };
        assert_eq!(idx(&x, &o), vec![1, 3, 5, 9]);
    }

    #[test]
    fn distance_ties_keep_the_rightmost() {
        // Equal heights closer than the distance: the rightmost is visited first (our stable
        // order; scipy agrees here, but not always for many tied peaks, see select_by_distance).
        let x = [0., 2., 0., 2., 0.];
        let o = PeakOptions { distance: Some(3.0), ..Default::default() };
        assert_eq!(idx(&x, &o), vec![3]);
    }

    #[test]
    fn distance_is_applied_before_prominence() {
        // The higher but barely prominent peak at 3 removes the peak at 1 by distance, and is
        // then removed itself by prominence (values checked against scipy 1.x).
        let x = [0., 3., 0., 5., 4.8, 4.9, 6., 0.];
        let o = PeakOptions { distance: Some(3.0), prominence: Some(1.0), ..Default::default() };
        assert_eq!(idx(&x, &o), vec![6]);
        let o = PeakOptions { prominence: Some(1.0), ..Default::default() };
        assert_eq!(idx(&x, &o), vec![1, 6]);
    }

    #[test]
    fn invalid_options_are_typed_errors() {
        let x = [0., 1., 0.];
        let o = PeakOptions { distance: Some(0.5), ..Default::default() };
        assert_eq!(try_find_peaks(&x, &o), Err(PeakError::Distance(0.5)));
        let o = PeakOptions { wlen: Some(1.0), ..Default::default() };
        assert_eq!(try_find_peaks(&x, &o), Err(PeakError::Wlen(1.0)));
        let o = PeakOptions { distance: Some(f64::NAN), ..Default::default() };
        assert!(try_find_peaks(&x, &o).is_err());
    }

    #[test]
    fn nan_is_never_a_peak() {
        let x = [0., f64::NAN, 0., 1., 0.];
        assert_eq!(idx(&x, &PeakOptions::default()), vec![3]);
    }
}
