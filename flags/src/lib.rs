//! The text forms the binaries' flags take, parsed one way for both
//! `quiver-server` and `quiver-client`:
//!
//! - durations: a number with a unit (`2s`, `500ms`, `1m`, `1h 30m`, as
//!   `humantime` reads them) or a bare number of seconds (`30`, `0.5`), so
//!   that commands written before units were accepted still mean the same;
//! - durations that must carry a unit ([`duration_with_unit`]), for limits
//!   counted in milliseconds (`--max-rtt-p99 50ms`): a bare `50` read as
//!   seconds would loosen the limit a thousand times without a word, so it
//!   is refused;
//! - percentages (`1%`, `0.5%`): the `%` is required. A bare `1` could be
//!   read as 1% or as the fraction 1 (100%); a pass/fail gate that picks the
//!   other reading passes everything, so a bare number is refused with the
//!   spelling to use.
//!
//! Each parser has the `fn(&str) -> Result<T, FlagError>` shape that clap's
//! `value_parser` takes. [`console`] is how both print errors and logs;
//! [`process`] what both report of their own CPU.

use std::time::Duration;

pub mod console;
pub mod process;

/// A flag value that does not read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FlagError {
    #[error("`{text}` is not a duration: {reason} (write it like 2s, 500ms or 1m)")]
    Duration { text: String, reason: String },
    #[error("`{text}` has no unit: write it like 50ms or 2s")]
    NoUnit { text: String },
    #[error("`{text}` is a bare number: write it as a percentage with a % sign, like 1%")]
    BareNumber { text: String },
    #[error("`{text}` is not a percentage (like 1% or 0.5%)")]
    Percent { text: String },
    #[error("`{text}` is not between 0% and 100%")]
    PercentRange { text: String },
}

fn duration_error(text: &str, reason: impl ToString) -> FlagError {
    FlagError::Duration {
        text: text.to_string(),
        reason: reason.to_string(),
    }
}

/// A bare number of seconds, if `text` is one.
fn bare_seconds(text: &str) -> Option<Result<f64, FlagError>> {
    let seconds: f64 = text.parse().ok()?;
    Some(if !seconds.is_finite() {
        Err(duration_error(text, "not a finite number"))
    } else if seconds < 0.0 {
        Err(duration_error(text, "it is negative"))
    } else {
        Ok(seconds)
    })
}

fn with_unit(text: &str) -> Result<Duration, FlagError> {
    humantime::parse_duration(text).map_err(|e| duration_error(text, e))
}

/// A duration: `2s`, `500ms`, `1m`, or a bare number of seconds (`2.5`).
pub fn duration(text: &str) -> Result<Duration, FlagError> {
    let text = text.trim();
    match bare_seconds(text) {
        Some(seconds) => Duration::try_from_secs_f64(seconds?).map_err(|e| duration_error(text, e)),
        None => with_unit(text),
    }
}

/// [`duration`] in seconds as an `f64`. A bare number is read as `f64`
/// directly, so `0.1` is exactly the `f64` 0.1 (a detour through
/// [`Duration`] would round it to whole nanoseconds).
pub fn seconds(text: &str) -> Result<f64, FlagError> {
    let text = text.trim();
    match bare_seconds(text) {
        Some(seconds) => seconds,
        None => with_unit(text).map(|d| d.as_secs_f64()),
    }
}

/// A duration that must name its unit (`50ms`, `0.05s`); a bare number is
/// refused.
pub fn duration_with_unit(text: &str) -> Result<Duration, FlagError> {
    let text = text.trim();
    if text.parse::<f64>().is_ok() {
        return Err(FlagError::NoUnit {
            text: text.to_string(),
        });
    }
    with_unit(text)
}

/// A percentage, `1%` or `0.5%`, as a fraction (0.01, 0.005); 0% to 100%.
pub fn percent(text: &str) -> Result<f64, FlagError> {
    let text = text.trim();
    let Some(number) = text.strip_suffix('%') else {
        return Err(if text.parse::<f64>().is_ok() {
            FlagError::BareNumber {
                text: text.to_string(),
            }
        } else {
            FlagError::Percent {
                text: text.to_string(),
            }
        });
    };
    let value: f64 = number.trim().parse().map_err(|_| FlagError::Percent {
        text: text.to_string(),
    })?;
    if !(0.0..=100.0).contains(&value) {
        return Err(FlagError::PercentRange {
            text: text.to_string(),
        });
    }
    Ok(value / 100.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_take_units_or_bare_seconds() {
        assert_eq!(duration("2s"), Ok(Duration::from_secs(2)));
        assert_eq!(duration("500ms"), Ok(Duration::from_millis(500)));
        assert_eq!(duration("1m"), Ok(Duration::from_secs(60)));
        assert_eq!(duration(" 30 "), Ok(Duration::from_secs(30)));
        assert_eq!(duration("0.25"), Ok(Duration::from_millis(250)));
        assert_eq!(seconds("0.1"), Ok(0.1));
        assert_eq!(seconds("1m"), Ok(60.0));
        assert_eq!(seconds("10ms"), Ok(0.01));
        assert_eq!(duration("1.5s"), Ok(Duration::from_millis(1500)));
    }

    #[test]
    fn bad_durations_name_the_text_and_the_spelling() {
        for text in ["-1", "soon", "2 parsecs", "nan", "inf", "1e300"] {
            let message = duration(text).expect_err(text).to_string();
            assert!(message.contains(&format!("`{text}`")), "{message}");
            assert!(message.contains("like 2s, 500ms or 1m"), "{message}");
        }
        assert!(seconds("-0.5").is_err());
    }

    #[test]
    fn a_duration_with_a_unit_refuses_a_bare_number() {
        assert_eq!(duration_with_unit("50ms"), Ok(Duration::from_millis(50)));
        assert_eq!(duration_with_unit("0.05s"), Ok(Duration::from_millis(50)));
        let message = duration_with_unit("50").expect_err("bare").to_string();
        assert!(message.contains("has no unit"), "{message}");
        assert!(duration_with_unit("-3ms").is_err());
    }

    #[test]
    fn percentages_need_their_sign() {
        assert_eq!(percent("1%"), Ok(0.01));
        assert_eq!(percent("0.5 %"), Ok(0.005));
        assert_eq!(percent("100%"), Ok(1.0));
        let message = percent("1").expect_err("bare").to_string();
        assert!(message.contains("write it as a percentage"), "{message}");
        assert!(message.contains("1%"), "{message}");
        assert!(percent("150%").is_err());
        assert!(percent("-1%").is_err());
        assert!(
            percent("lots")
                .expect_err("bad")
                .to_string()
                .contains("lots")
        );
        assert!(percent("x%").is_err());
    }
}
