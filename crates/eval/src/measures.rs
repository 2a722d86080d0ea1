//! The motion measures: L1 wrist velocity and its distribution, mean-pose distance.

/// Per-frame L1 wrist velocities `(|Δx| + |Δy| + |Δz|) × fps` in m/s (thesis Eq. 5.6), one
/// per pair of consecutive frames, appended to `out`.
pub fn l1_velocities(track: &[[f64; 3]], fps: f64, out: &mut Vec<f64>) {
    out.extend(track.windows(2).map(|w| {
        let (a, b) = (w[0], w[1]);
        ((b[0] - a[0]).abs() + (b[1] - a[1]).abs() + (b[2] - a[2]).abs()) * fps
    }));
}

/// `track − origin`, frame by frame (lengths are equal for tracks of one take).
pub fn relative_to(track: &[[f64; 3]], origin: &[[f64; 3]]) -> Vec<[f64; 3]> {
    track.iter().zip(origin).map(|(p, o)| [p[0] - o[0], p[1] - o[1], p[2] - o[2]]).collect()
}

/// Linear resampling of a track sampled at `fps` onto a grid at `target_fps` starting at the
/// first frame. A per-frame L1 velocity depends on the sampling rate (finer sampling sees more
/// of the path's wiggles), so takes are compared on one grid.
pub fn resample(track: &[[f64; 3]], fps: f64, target_fps: f64) -> Vec<[f64; 3]> {
    let n = track.len();
    if n < 2 || !(fps > 0.0 && target_fps > 0.0) {
        return track.to_vec();
    }
    let span = (n - 1) as f64 / fps;
    let m = (span * target_fps + 1e-9).floor() as usize + 1;
    (0..m)
        .map(|k| {
            let x = k as f64 / target_fps * fps;
            let i = (x.floor() as usize).min(n - 2);
            let f = x - i as f64;
            let (a, b) = (track[i], track[i + 1]);
            [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])]
        })
        .collect()
}

/// Median (mean of the two middle values for an even count); `None` when empty.
pub fn median(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(if v.len() % 2 == 1 { v[m] } else { 0.5 * (v[m - 1] + v[m]) })
}

/// Normalised histogram on `bins` equal bins over `[0, max]`; values above `max` count in the
/// last bin, so that fast outliers still weigh in the distance instead of vanishing. Empty
/// input gives all zeros.
pub fn histogram(values: &[f64], bins: usize, max: f64) -> Vec<f64> {
    let bins = bins.max(1);
    let mut h = vec![0.0; bins];
    if values.is_empty() {
        return h;
    }
    let w = max / bins as f64;
    for &v in values {
        let b = if v.is_finite() && v > 0.0 {
            ((v / w) as usize).min(bins - 1)
        } else if v > 0.0 {
            bins - 1
        } else {
            0
        };
        h[b] += 1.0;
    }
    let total = values.len() as f64;
    for x in &mut h {
        *x /= total;
    }
    h
}

/// Hellinger distance `sqrt(½ Σ (√p − √q)²)` of two normalised histograms, in `[0, 1]`:
/// 0 for identical distributions, 1 for disjoint ones. Written as a sum of squares rather than
/// `sqrt(1 − Σ √(pq))` so that identical histograms give exactly 0.
pub fn hellinger(p: &[f64], q: &[f64]) -> f64 {
    let s: f64 = p.iter().zip(q).map(|(a, b)| (a.sqrt() - b.sqrt()).powi(2)).sum();
    (0.5 * s).sqrt().min(1.0)
}

/// Mean Euclidean distance of the points of `tracks` from each track's own mean position
/// (metres): how far the wrists travel away from their average pose.
pub fn mean_pose_distance(tracks: &[&[[f64; 3]]]) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for t in tracks {
        if t.is_empty() {
            continue;
        }
        let n = t.len() as f64;
        let mut m = [0.0; 3];
        for p in t.iter() {
            for k in 0..3 {
                m[k] += p[k] / n;
            }
        }
        for p in t.iter() {
            sum += ((p[0] - m[0]).powi(2) + (p[1] - m[1]).powi(2) + (p[2] - m[2]).powi(2)).sqrt();
        }
        count += t.len();
    }
    if count == 0 {
        0.0
    } else {
        sum / count as f64
    }
}

/// `track` relative to `origin` (when given), resampled from `fps` to `target` when they differ by
/// more than 0.5 %: the grid every speed measure is taken on.
pub fn on_grid(track: &[[f64; 3]], origin: Option<&[[f64; 3]]>, fps: f64, target: f64) -> Vec<[f64; 3]> {
    let rel;
    let track = match origin {
        Some(o) => {
            rel = relative_to(track, o);
            &rel[..]
        }
        None => track,
    };
    if ((fps - target) / target).abs() > 0.005 {
        resample(track, fps, target)
    } else {
        track.to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_odd_even_empty() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }

    #[test]
    fn histogram_clamps_and_normalises() {
        let h = histogram(&[0.0, 0.05, 0.99, 5.0], 10, 1.0);
        assert_eq!(h.len(), 10);
        assert!((h.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert_eq!(h[0], 0.5);
        assert_eq!(h[9], 0.5);
    }

    #[test]
    fn hellinger_bounds() {
        let p = [0.25, 0.25, 0.5, 0.0];
        assert_eq!(hellinger(&p, &p), 0.0);
        assert!((hellinger(&[1.0, 0.0], &[0.0, 1.0]) - 1.0).abs() < 1e-12);
        let h = hellinger(&[0.5, 0.5], &[1.0, 0.0]);
        assert!(h > 0.0 && h < 1.0);
    }

    #[test]
    fn resample_keeps_a_line_a_line() {
        let t: Vec<[f64; 3]> = (0..61).map(|i| [i as f64 / 60.0, 0.0, 0.0]).collect();
        let r = resample(&t, 60.0, 30.0);
        assert_eq!(r.len(), 31);
        for (k, p) in r.iter().enumerate() {
            assert!((p[0] - k as f64 / 30.0).abs() < 1e-12);
        }
    }

    #[test]
    fn mean_pose_distance_of_a_circle_is_its_radius() {
        let t: Vec<[f64; 3]> = (0..360)
            .map(|i| {
                let a = (i as f64).to_radians();
                [0.2 * a.cos(), 1.0, 0.2 * a.sin()]
            })
            .collect();
        assert!((mean_pose_distance(&[&t]) - 0.2).abs() < 1e-9);
    }
}
