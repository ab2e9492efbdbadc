//! Numbers in messages, in their shortest form.
//!
//! Rust's `{}` prints an `f64` with the fewest digits that read back to the
//! same value, but never in scientific notation: `1e308` becomes a 309-digit
//! integer and `1e-300` three hundred zeros. [`Num`] prints the same
//! shortest round-trip digits, switching to scientific notation (`1e308`,
//! `1.5e-9`) when that is more than [`PLAIN_SLACK`] characters shorter, so
//! everyday values keep their plain form (`900`, `86.4`, `-3600`, `0.001`).

use std::fmt;

/// How many characters longer than the scientific form the plain form may
/// be and still be chosen (`1000` rather than `1e3`, `1e6` rather than
/// `1000000`).
pub const PLAIN_SLACK: usize = 3;

/// An `f64` displayed in its shortest round-trip form (see the module).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let value = self.0;
        if !value.is_finite() {
            return write!(f, "{value}");
        }
        let plain = format!("{value}");
        let scientific = format!("{value:e}");
        if plain.len() <= scientific.len() + PLAIN_SLACK {
            f.write_str(&plain)
        } else {
            f.write_str(&scientific)
        }
    }
}

/// `value` rounded to 12 significant digits: rid of the last-bit noise of a
/// unit conversion (−90 °C is 183.14999999999998 K in binary), for showing
/// a bound, never for computing with it.
pub fn tidy(value: f64) -> f64 {
    format!("{value:.11e}").parse().unwrap_or(value)
}

/// `value` in its shortest form, as [`Num`] displays it.
pub fn shortest(value: f64) -> String {
    Num(value).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn everyday_values_stay_plain() {
        for (value, text) in [
            (900.0, "900"),
            (86.4, "86.4"),
            (-3600.0, "-3600"),
            (0.001, "0.001"),
            (5273.15, "5273.15"),
            (1000.0, "1000"),
            (36000.0, "36000"),
            (0.0, "0"),
        ] {
            assert_eq!(shortest(value), text);
        }
    }

    #[test]
    fn huge_and_tiny_values_are_scientific() {
        assert_eq!(shortest(1e308), "1e308");
        assert_eq!(shortest(-1e30), "-1e30");
        assert_eq!(shortest(1e-9), "1e-9");
        assert_eq!(shortest(1e-300), "1e-300");
        assert_eq!(shortest(1e6), "1e6");
        assert_eq!(shortest(1.2380497283990244e-11), "1.2380497283990244e-11");
        assert_eq!(shortest(f64::MAX), "1.7976931348623157e308");
    }

    #[test]
    fn tidy_hides_conversion_noise_only() {
        assert_eq!(tidy(-90.0 + 273.15), 183.15);
        assert_eq!(tidy(183.15 - 273.15), -90.0);
        assert_eq!(tidy(1e30), 1e30);
        assert_eq!(tidy(0.1 + 0.2), 0.3);
        assert_eq!(tidy(123.456789), 123.456789);
    }

    #[test]
    fn non_finite_values_read_as_rust_writes_them() {
        assert_eq!(shortest(f64::NAN), "NaN");
        assert_eq!(shortest(f64::INFINITY), "inf");
        assert_eq!(shortest(f64::NEG_INFINITY), "-inf");
    }

    #[test]
    fn the_digits_read_back_to_the_same_value() {
        for value in [1e308, 1.5e-9, 123456.789, -2.5e-7, 4.9e-324] {
            assert_eq!(shortest(value).parse::<f64>(), Ok(value));
        }
    }
}
