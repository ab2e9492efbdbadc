//! Which input value holds at a time: fmpy's rules (the default) or a
//! zero-order hold of every row.
//!
//! fmpy 0.3 (`fmpy/simulation.py`, class `Input`), which this follows to
//! the bit:
//!
//! * a Real input of variability `continuous` is *continuous*: linear
//!   between the rows around t, `w0·v0 + w1·v1` with `w0 = (t1 − t) /
//!   (t1 − t0)`, `w1 = 1 − w0` (`Input.interpolate`); at a time that
//!   repeats (a step change) the value of the last row of that time once
//!   the event is passed (`after_event`, as in every `fmi2DoStep`), of the
//!   first before (initialization);
//! * every other input (Integer, Boolean, Enumeration, String, and a Real
//!   of variability `discrete` or `tunable`) is *discrete*: the last row at
//!   or before t (after the event; the row before t when initializing);
//! * before the first row, the first row; after the last, the last;
//! * input events (`Input.findEvents`) are the times that repeat and, for
//!   inputs of variability `discrete` or `tunable`, the time of every row
//!   whose value differs from the row before. A master whose FMU has
//!   `canHandleVariableCommunicationStepSize` puts a communication point at
//!   each one (`simulateCS`);
//! * times are compared with Python's `math.isclose` (relative 1e-9, no
//!   absolute tolerance), events found by exact equality.
//!
//! [`Interpolation::Hold`] is `dhn simulate`'s earlier behaviour: every
//! input held from its row to the next, a change between communication
//! points taken at the next one, no event, no repeated time.

use super::inputs::Value;

/// How `dhn simulate` reads the input file between its rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Interpolation {
    /// As fmpy: continuous Real inputs linear between rows, a repeated time
    /// a step change, other inputs held, and a communication point at every
    /// input event when the FMU can vary its step.
    #[default]
    Linear,
    /// Every input held from its row's time to the next row's (the row at or
    /// before each communication point, within 1e-9 relative); changes
    /// between communication points wait for the next one; times must
    /// increase.
    Hold,
}

/// `math.isclose(a, b)` of Python: equal, or within 1e-9 of the larger
/// magnitude.
pub(super) fn isclose(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

/// How one input column is interpolated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kind {
    /// Linear between rows (a Real of variability `continuous`).
    Continuous,
    /// The last row at or before the time.
    Discrete,
}

/// The position of the first time `>= t` (numpy's `searchsorted`, left).
fn search(times: &[f64], t: f64) -> usize {
    times.partition_point(|&x| x < t)
}

/// The value of a discrete column at `t`: the row's index (fmpy's
/// `Input.interpolate` with `discrete=True`).
pub(super) fn discrete_row(times: &[f64], t: f64, after_event: bool) -> usize {
    let n = times.len();
    if n < 2 {
        return 0;
    }
    let i0 = search(times, t);
    if i0 == 0 {
        return 0;
    }
    if i0 == n {
        return n - 1;
    }
    let mut i = i0 - 1;
    if after_event {
        while i + 1 < n && (times[i + 1] < t || isclose(t, times[i + 1])) {
            i += 1;
        }
    }
    i
}

/// The value of a continuous column (`value(row)`) at `t` (fmpy's
/// `Input.interpolate` with `discrete=False`).
pub(super) fn continuous(
    times: &[f64],
    value: impl Fn(usize) -> f64,
    t: f64,
    after_event: bool,
) -> f64 {
    let n = times.len();
    if n < 2 {
        return value(0);
    }
    let mut i0 = search(times, t);
    if i0 == 0 {
        return value(0);
    }
    if i0 == n {
        return value(n - 1);
    }
    if isclose(t, times[i0]) && i0 < n - 1 && isclose(times[i0], times[i0 + 1]) {
        if after_event {
            while i0 < n - 1 && isclose(times[i0], times[i0 + 1]) {
                i0 += 1;
            }
        }
        return value(i0);
    }
    let (t0, t1) = (times[i0 - 1], times[i0]);
    let w0 = (t1 - t) / (t1 - t0);
    let w1 = 1.0 - w0;
    w0 * value(i0 - 1) + w1 * value(i0)
}

/// The input events of a table (fmpy's `Input.findEvents`), sorted and
/// unique: every time that repeats, and the time of each row where a
/// column in `events_of` changes value.
pub(super) fn events(times: &[f64], rows: &[Vec<Value>], events_of: &[bool]) -> Vec<f64> {
    let mut events = Vec::new();
    if times.len() < 2 {
        return events;
    }
    for i in 1..times.len() {
        let repeated = times[i] == times[i - 1];
        let changed = events_of
            .iter()
            .enumerate()
            .any(|(c, &e)| e && rows[i][c] != rows[i - 1][c]);
        if repeated {
            events.push(times[i - 1]);
        }
        if changed {
            events.push(times[i]);
        }
    }
    events.sort_by(f64::total_cmp);
    events.dedup();
    events
}

/// The first event after `t` (and not close to it), if any (fmpy's
/// `Input.nextEvent`).
pub(super) fn next_event(events: &[f64], t: f64) -> Option<f64> {
    events.iter().copied().find(|&e| e > t && !isclose(e, t))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIMES: [f64; 5] = [0.0, 2.0, 2.0, 4.0, 8.0];
    const VALUES: [f64; 5] = [0.0, 1.0, 5.0, 7.0, 3.0];

    fn at(t: f64, after_event: bool) -> f64 {
        continuous(&TIMES, |i| VALUES[i], t, after_event)
    }

    #[test]
    fn continuous_values_are_linear_with_step_changes_at_repeated_times() {
        assert_eq!(at(-1.0, true), 0.0, "before the first row");
        assert_eq!(at(1.0, true), 0.5);
        assert_eq!(at(2.0, false), 1.0, "before the event");
        assert_eq!(at(2.0, true), 5.0, "after the event");
        assert_eq!(at(3.0, true), 6.0);
        assert_eq!(at(4.0, true), 7.0, "a row's time: its value, exactly");
        assert_eq!(at(6.0, true), 5.0);
        assert_eq!(at(9.0, true), 3.0, "after the last row");
        // fmpy's weights: 0.1 of the way is not exact in binary.
        let w0 = (2.0 - 0.2) / 2.0;
        assert_eq!(at(0.2, true), w0 * 0.0 + (1.0 - w0) * 1.0);
    }

    #[test]
    fn discrete_values_are_held_with_the_row_before_until_the_event() {
        let row = |t, after| discrete_row(&TIMES, t, after);
        assert_eq!(row(-1.0, true), 0);
        assert_eq!(row(1.0, true), 0);
        assert_eq!(row(2.0, false), 0, "initialization: the row before");
        assert_eq!(row(2.0, true), 2, "after the event: the last row of t = 2");
        assert_eq!(row(2.0 + 1e-12, true), 2, "close counts as equal");
        assert_eq!(row(3.9, true), 2);
        assert_eq!(row(8.0, true), 4);
        assert_eq!(row(100.0, true), 4);
    }

    #[test]
    fn events_are_repeated_times_and_changes_of_discrete_columns() {
        let rows: Vec<Vec<Value>> = [1, 1, 1, 2, 2]
            .iter()
            .map(|&k| vec![Value::Integer(k), Value::Real(f64::from(k))])
            .collect();
        assert_eq!(events(&TIMES, &rows, &[false, false]), [2.0]);
        assert_eq!(events(&TIMES, &rows, &[true, false]), [2.0, 4.0]);
        let e = events(&TIMES, &rows, &[true, true]);
        assert_eq!(next_event(&e, 0.0), Some(2.0));
        assert_eq!(next_event(&e, 2.0), Some(4.0));
        assert_eq!(next_event(&e, 4.0 - 1e-12), None, "4 is close to now");
    }

    #[test]
    fn isclose_is_relative_only() {
        assert!(isclose(1e9, 1e9 + 0.5));
        assert!(!isclose(0.0, 1e-300));
        assert!(isclose(0.0, 0.0));
    }
}
