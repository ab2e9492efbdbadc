//! How many steps a scenario asks for, and whether its time grid holds:
//! a run is bounded by a step count ([`Limits::max_steps`], by default
//! [`DEFAULT_MAX_STEPS`]; `dhn run --max-steps N` raises it), and its step
//! must be resolvable at the run's last time (t + T_s > t).

use std::path::Path;

use models::Num;

use super::ScenarioError;

/// The most steps a run takes unless asked for more: 100 000 (over 1000
/// days at T_s = 15 min, 27 h at 1 s); `results.csv` then holds about
/// 100 MB for the paper's three buildings.
pub const DEFAULT_MAX_STEPS: usize = 100_000;

/// No run takes more steps than this, whatever the limit: t_k = k T_s is
/// exact only while k fits the 53 bits of an `f64`'s mantissa.
pub const MAX_EXACT_STEPS: usize = 1 << 53;

/// Relative tolerance on duration / T_s being an integer.
const STEP_COUNT_TOLERANCE: f64 = 1e-9;

/// Bounds on the work a scenario may ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// The most steps a run may take.
    pub max_steps: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_steps: DEFAULT_MAX_STEPS,
        }
    }
}

/// A time grid: `span_s / step_s` steps, whose largest time in magnitude
/// is `last_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Grid {
    /// The time the steps cover \[s\], ≥ 0.
    pub span_s: f64,
    /// The largest |t| of the grid \[s\].
    pub last_s: f64,
    /// The step \[s\], positive and finite.
    pub step_s: f64,
}

/// Why a [`Grid`] is refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum GridError {
    /// More steps than allowed (`steps`, not rounded).
    TooMany { steps: f64, max_steps: u64 },
    /// t + step == t at the grid's last time.
    BelowResolution,
    /// The span is not a whole number of steps (`steps`, not rounded).
    NotWhole { steps: f64 },
}

/// The number of steps of `grid`: at most `max_steps` (and 2^53, where
/// t_k = k·step stops being exact), the step resolvable at the last time,
/// and a whole number (within 1e-9 relative). Shared by scenarios and
/// `dhn simulate`.
pub(crate) fn count(grid: &Grid, max_steps: u64) -> Result<u64, GridError> {
    let ratio = grid.span_s / grid.step_s;
    let max_steps = max_steps.min(MAX_EXACT_STEPS as u64);
    // Step counts up to 2^53 are exact in an f64.
    if ratio > max_steps as f64 {
        return Err(GridError::TooMany {
            steps: ratio,
            max_steps,
        });
    }
    if grid.last_s + grid.step_s == grid.last_s {
        return Err(GridError::BelowResolution);
    }
    let steps = ratio.round();
    if (ratio - steps).abs() > STEP_COUNT_TOLERANCE * ratio {
        return Err(GridError::NotWhole { steps: ratio });
    }
    // A whole number in [0, 2^53]: the conversion is exact.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    Ok(steps as u64)
}

/// The number of steps N = duration / T_s of a scenario `file`: both
/// positive and finite (already checked), N within the limit, T_s
/// resolvable at t = duration, and N a whole number.
pub(super) fn step_count(
    file: &Path,
    duration_s: f64,
    sample_time_s: f64,
    limits: &Limits,
) -> Result<usize, ScenarioError> {
    let invalid = |field: &str, value: f64, expected: String| ScenarioError::Invalid {
        file: file.to_owned(),
        field: field.to_owned(),
        value: Num(value).to_string(),
        expected,
    };
    let not_whole = |ratio: f64| {
        invalid(
            "sample_time_s",
            sample_time_s,
            format!(
                "a step that divides duration_s = {} exactly (duration_s / sample_time_s = {} is not an integer)",
                Num(duration_s),
                Num(ratio)
            ),
        )
    };
    let grid = Grid {
        span_s: duration_s,
        last_s: duration_s,
        step_s: sample_time_s,
    };
    let max_steps = u64::try_from(limits.max_steps).unwrap_or(u64::MAX);
    match count(&grid, max_steps) {
        Ok(0) => Err(not_whole(duration_s / sample_time_s)),
        // At most 2^53 (checked), which fits a usize on 64-bit targets.
        Ok(steps) => Ok(usize::try_from(steps).unwrap_or(usize::MAX)),
        Err(GridError::TooMany { steps, max_steps }) => Err(ScenarioError::TooManySteps {
            file: file.to_owned(),
            duration_s,
            sample_time_s,
            steps,
            max_steps: usize::try_from(max_steps).unwrap_or(usize::MAX),
        }),
        Err(GridError::BelowResolution) => Err(invalid(
            "sample_time_s",
            sample_time_s,
            format!(
                "a step above the time resolution at t = duration_s = {} s (t + sample_time_s == t there)",
                Num(duration_s)
            ),
        )),
        Err(GridError::NotWhole { steps }) => Err(not_whole(steps)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(duration_s: f64, sample_time_s: f64, max_steps: usize) -> Result<usize, String> {
        step_count(
            Path::new("s.json"),
            duration_s,
            sample_time_s,
            &Limits { max_steps },
        )
        .map_err(|e| e.to_string())
    }

    #[test]
    fn the_paper_day_has_96_steps() {
        assert_eq!(count(86_400.0, 900.0, DEFAULT_MAX_STEPS), Ok(96));
    }

    #[test]
    fn a_huge_duration_names_the_fields_and_the_limit_in_short_numbers() {
        let err = count(1e308, 900.0, DEFAULT_MAX_STEPS).expect_err("too long");
        assert_eq!(
            err,
            "s.json: `duration_s` = 1e308 with `sample_time_s` = 900 is 1.1111111111111111e305 steps: \
             expected at most 100000 (run with `dhn run --max-steps N` to allow more)"
        );
    }

    #[test]
    fn the_limit_can_be_raised_but_not_beyond_exact_times() {
        assert!(count(86_400.0, 1.0, DEFAULT_MAX_STEPS).is_ok());
        assert!(count(864_000.0, 1.0, DEFAULT_MAX_STEPS).is_err());
        assert_eq!(count(864_000.0, 1.0, 1_000_000), Ok(864_000));
        let err = count(1e17, 10.0, usize::MAX).expect_err("beyond 2^53");
        assert!(err.contains("at most 9007199254740992"), "{err}");
    }

    #[test]
    fn a_step_below_the_time_resolution_is_refused() {
        // 2^53 + 1 == 2^53: the last step would not advance the time.
        let duration_s = MAX_EXACT_STEPS as f64;
        let err = count(duration_s, 1.0, usize::MAX).expect_err("t + h == t");
        assert!(err.contains("`sample_time_s` = 1"), "{err}");
        assert!(
            err.contains("time resolution at t = duration_s = 9007199254740992 s"),
            "{err}"
        );
    }

    #[test]
    fn a_step_that_does_not_divide_is_refused() {
        let err = count(86_400.0, 1000.0, DEFAULT_MAX_STEPS).expect_err("86.4 steps");
        assert!(err.contains("`sample_time_s` = 1000"), "{err}");
        assert!(err.contains("86.4"), "{err}");
    }
}
