//! `--dt-schedule`: changes of the step at given step counts, written
//! `STEP:DT,STEP:DT,...` (e.g. `0:0.016667,300:0.05`).

use std::fmt;
use std::str::FromStr;

use quiver_physics::{World, WorldSettings};

/// Step sizes to switch to, each before the step that follows `step` steps
/// (so an entry at 0 applies before the first step). Steps strictly increase.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DtSchedule {
    entries: Vec<(u64, f64)>,
}

impl DtSchedule {
    /// The `(step, dt)` entries, in order.
    pub fn entries(&self) -> &[(u64, f64)] {
        &self.entries
    }

    /// The dt to switch to once `steps_done` steps have run, if any.
    pub fn at(&self, steps_done: u64) -> Option<f64> {
        self.entries
            .binary_search_by_key(&steps_done, |&(step, _)| step)
            .ok()
            .map(|i| self.entries[i].1)
    }
}

/// Whether the engine accepts `dt`, by its own rule (an empty world refuses it or not).
fn check_dt(dt: f64) -> Result<(), String> {
    World::new(WorldSettings::default(), dt)
        .map(drop)
        .map_err(|e| e.to_string())
}

impl FromStr for DtSchedule {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let mut entries: Vec<(u64, f64)> = Vec::new();
        for (n, entry) in text.split(',').map(str::trim).enumerate() {
            let at = |reason: String| format!("entry {} (`{entry}`): {reason}", n + 1);
            let (step, dt) = entry
                .split_once(':')
                .ok_or_else(|| at("expected STEP:DT, e.g. 300:0.05".to_owned()))?;
            let step: u64 = step
                .trim()
                .parse()
                .map_err(|e| at(format!("step `{}`: {e}", step.trim())))?;
            let dt: f64 = dt
                .trim()
                .parse()
                .map_err(|e| at(format!("dt `{}`: {e}", dt.trim())))?;
            check_dt(dt).map_err(at)?;
            if let Some(&(previous, _)) = entries.last()
                && step <= previous
            {
                return Err(at(format!(
                    "step {step} must be after the previous entry's step {previous}"
                )));
            }
            entries.push((step, dt));
        }
        Ok(Self { entries })
    }
}

impl fmt::Display for DtSchedule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, (step, dt)) in self.entries.iter().enumerate() {
            if i > 0 {
                f.write_str(",")?;
            }
            write!(f, "{step}:{dt}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_entries_and_looks_them_up() {
        let s: DtSchedule = "0:0.016667, 300:0.05".parse().expect("valid schedule");
        assert_eq!(s.entries(), &[(0, 0.016667), (300, 0.05)]);
        assert_eq!(s.at(0), Some(0.016667));
        assert_eq!(s.at(299), None);
        assert_eq!(s.at(300), Some(0.05));
        assert_eq!(s.to_string(), "0:0.016667,300:0.05");
    }

    #[test]
    fn refuses_bad_entries_naming_them() {
        let error = |text: &str| text.parse::<DtSchedule>().expect_err(text);
        assert!(error("300:0.05,10:0.01").contains("entry 2 (`10:0.01`): step 10 must be after"));
        assert!(error("5:0.01,5:0.02").contains("step 5 must be after"));
        assert!(error("0:0").contains("entry 1 (`0:0`): dt = 0 is out of range"));
        assert!(error("0:-1").contains("out of range"));
        assert!(error("0:nan").contains("must be finite"));
        assert!(error("0:2").contains("out of range"));
        assert!(error("10").contains("expected STEP:DT"));
        assert!(error("x:0.1").contains("step `x`"));
        assert!(error("-1:0.1").contains("step `-1`"));
        assert!(error("1:fast").contains("dt `fast`"));
        assert!(error("").contains("expected STEP:DT"));
    }
}
