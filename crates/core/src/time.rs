//! Time in ggflow.
//!
//! Every stream element carries a timestamp in **integer microseconds since the start of the
//! input** ([`Micros`]). One unit for every stream keeps multi-input nodes, frontiers and latency
//! arithmetic simple; elements that need sample accuracy (audio blocks) also carry their exact
//! sample index. A stream's frontier is a promise: no element with an earlier timestamp will follow.
//! [`END`] is the frontier of a finished stream.

/// A timestamp or duration in microseconds.
pub type Micros = u64;

/// The frontier of a stream that has ended.
pub const END: Micros = Micros::MAX;

/// Microseconds of the sample at `index` of a stream sampled at `rate` Hz, rounded down.
pub fn sample_time(index: u64, rate: f64) -> Micros {
    if rate <= 0.0 {
        return 0;
    }
    ((index as f64) * 1e6 / rate).floor() as Micros
}

/// Milliseconds to microseconds, rounded to the nearest microsecond (negative values clamp to 0).
pub fn ms(value: f64) -> Micros {
    if value <= 0.0 {
        0
    } else {
        (value * 1000.0).round() as Micros
    }
}

/// Seconds as a float, for display and CSV output.
pub fn seconds(t: Micros) -> f64 {
    t as f64 / 1e6
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_times_are_exact_on_integral_rates() {
        assert_eq!(sample_time(160, 16000.0), 10_000);
        assert_eq!(sample_time(1, 16000.0), 62);
        assert_eq!(sample_time(441, 44100.0), 10_000);
        assert_eq!(ms(12.5), 12_500);
        assert_eq!(ms(-3.0), 0);
    }
}
