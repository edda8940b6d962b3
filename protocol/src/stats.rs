//! A small log-bucket histogram for timings and intervals: constant memory,
//! O(1) record, quantiles within one bucket (about 5%).
//!
//! It serialises as its non-empty buckets (`[[index, count], ...]`) with the
//! count, sum and maximum, so that reports written by separate processes
//! merge into exact quantiles of the whole (never averages of quantiles);
//! reading one back refuses a bucket index out of range, counts that do
//! not add up, or a total above [`MOST_VALUES`].

use serde::{Deserialize, Serialize};

/// Buckets grow by this factor.
const GROWTH: f64 = 1.05;
/// Values below this land in bucket 0.
const SMALLEST: f64 = 1.0e-3;
const BUCKETS: usize = 512;
/// The most values a histogram read back may hold (2^53, where JSON numbers
/// stop being exact). No run records that many; the bound is what lets
/// reports from up to 2^11 processes merge without overflowing a count.
pub const MOST_VALUES: u64 = 1 << 53;

/// Records non-negative values (e.g. milliseconds) and answers quantiles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(into = "Sparse", try_from = "Sparse")]
pub struct Histogram {
    counts: Vec<u64>,
    total: u64,
    max: f64,
    sum: f64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self {
            counts: vec![0; BUCKETS],
            total: 0,
            max: 0.0,
            sum: 0.0,
        }
    }
}

fn bucket_of(value: f64) -> usize {
    if !(value > SMALLEST) {
        return 0;
    }
    let b = ((value / SMALLEST).ln() / GROWTH.ln()).floor() as usize + 1;
    b.min(BUCKETS - 1)
}

/// The upper edge of bucket `b`.
fn edge(b: usize) -> f64 {
    if b == 0 {
        SMALLEST
    } else {
        SMALLEST * GROWTH.powi(b as i32)
    }
}

/// A histogram as written: its non-empty buckets.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Sparse {
    buckets: Vec<(usize, u64)>,
    total: u64,
    max: f64,
    sum: f64,
}

impl From<Histogram> for Sparse {
    fn from(h: Histogram) -> Self {
        Self {
            buckets: h
                .counts
                .iter()
                .enumerate()
                .filter(|(_, n)| **n > 0)
                .map(|(b, n)| (b, *n))
                .collect(),
            total: h.total,
            max: h.max,
            sum: h.sum,
        }
    }
}

impl TryFrom<Sparse> for Histogram {
    type Error = String;

    fn try_from(s: Sparse) -> Result<Self, String> {
        if s.total > MOST_VALUES {
            return Err(format!(
                "histogram total {} is above the most a run records, 2^53",
                s.total
            ));
        }
        let mut h = Histogram::default();
        let mut counted = 0u64;
        for (b, n) in s.buckets {
            let slot = h
                .counts
                .get_mut(b)
                .ok_or_else(|| format!("histogram bucket {b} is past the last, {}", BUCKETS - 1))?;
            // Each count is checked against the total before it is added,
            // so no sum of them can overflow.
            if n > s.total - counted {
                return Err(format!(
                    "histogram buckets hold more values than its total says, {}",
                    s.total
                ));
            }
            counted += n;
            *slot += n;
        }
        if counted != s.total {
            return Err(format!(
                "histogram buckets hold {counted} values but its total says {}",
                s.total
            ));
        }
        if !(s.max.is_finite() && s.sum.is_finite() && s.max >= 0.0 && s.sum >= 0.0) {
            return Err(format!(
                "histogram max {} and sum {} must be finite and not negative",
                s.max, s.sum
            ));
        }
        h.total = s.total;
        h.max = s.max;
        h.sum = s.sum;
        Ok(h)
    }
}

impl Histogram {
    pub fn record(&mut self, value: f64) {
        let value = if value.is_finite() {
            value.max(0.0)
        } else {
            return;
        };
        self.counts[bucket_of(value)] += 1;
        self.total += 1;
        self.sum += value;
        self.max = self.max.max(value);
    }

    pub fn count(&self) -> u64 {
        self.total
    }

    pub fn max(&self) -> f64 {
        self.max
    }

    pub fn mean(&self) -> f64 {
        if self.total == 0 {
            0.0
        } else {
            self.sum / self.total as f64
        }
    }

    /// The value below which a fraction `q` of the records fall (bucket upper
    /// edge, never above the maximum seen); 0 when empty.
    pub fn quantile(&self, q: f64) -> f64 {
        if self.total == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.total as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (b, &n) in self.counts.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return edge(b).min(self.max);
            }
        }
        self.max
    }

    pub fn clear(&mut self) {
        *self = Self::default();
    }

    /// Adds `other`'s values. Counts saturate rather than wrap: histograms
    /// read back hold at most [`MOST_VALUES`], so fewer than 2^11 of them
    /// merge exactly, and more cannot panic or wrap to a small count.
    pub fn merge(&mut self, other: &Histogram) {
        for (a, b) in self.counts.iter_mut().zip(&other.counts) {
            *a = a.saturating_add(*b);
        }
        self.total = self.total.saturating_add(other.total);
        self.sum += other.sum;
        self.max = self.max.max(other.max);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_within_a_bucket() {
        let mut h = Histogram::default();
        for i in 1..=1000 {
            h.record(i as f64 * 0.01);
        }
        let p50 = h.quantile(0.5);
        let p99 = h.quantile(0.99);
        assert!((p50 - 5.0).abs() / 5.0 < 0.06, "{p50}");
        assert!((p99 - 9.9).abs() / 9.9 < 0.06, "{p99}");
        assert!(p50 <= p99 && p99 <= h.max());
        assert_eq!(h.max(), 10.0);
    }

    #[test]
    fn empty_and_odd_values() {
        let mut h = Histogram::default();
        assert_eq!(h.quantile(0.99), 0.0);
        h.record(f64::NAN);
        h.record(-1.0);
        assert_eq!(h.count(), 1);
        assert_eq!(h.quantile(1.0), 0.0);
    }

    #[test]
    fn written_and_read_back_it_merges_as_the_whole() {
        let (mut a, mut b, mut whole) = (
            Histogram::default(),
            Histogram::default(),
            Histogram::default(),
        );
        for i in 0..500 {
            let v = 0.1 + f64::from(i) * 0.37 % 40.0;
            if i % 3 == 0 {
                a.record(v)
            } else {
                b.record(v)
            }
            whole.record(v);
        }
        let read = |h: &Histogram| -> Histogram {
            let bytes = crate::codec::encode(h, "histogram").expect("encodes");
            crate::codec::decode(&bytes, 1 << 20, "histogram").expect("decodes")
        };
        let mut merged = read(&a);
        merged.merge(&read(&b));
        assert_eq!(merged.count(), whole.count());
        for q in [0.5, 0.9, 0.99, 1.0] {
            assert_eq!(merged.quantile(q), whole.quantile(q), "q {q}");
        }
        assert!((merged.mean() - whole.mean()).abs() < 1e-9);
    }

    #[test]
    fn a_bucket_out_of_range_or_a_wrong_total_is_refused() {
        let bad = Sparse {
            buckets: vec![(BUCKETS, 1)],
            total: 1,
            max: 1.0,
            sum: 1.0,
        };
        let e = Histogram::try_from(bad).expect_err("out of range");
        assert!(e.contains("bucket 512"), "{e}");
        let bad = Sparse {
            buckets: vec![(3, 2)],
            total: 5,
            max: 1.0,
            sum: 1.0,
        };
        let e = Histogram::try_from(bad).expect_err("wrong total");
        assert!(e.contains("total says 5"), "{e}");
    }

    #[test]
    fn counts_that_would_overflow_are_refused_not_wrapped() {
        let bad = Sparse {
            buckets: vec![(3, u64::MAX), (4, 2)],
            total: 1,
            max: 1.0,
            sum: 1.0,
        };
        let e = Histogram::try_from(bad).expect_err("more than the total");
        assert!(e.contains("more values than its total"), "{e}");
        let bad = Sparse {
            buckets: vec![(3, u64::MAX)],
            total: u64::MAX,
            max: 1.0,
            sum: 1.0,
        };
        let e = Histogram::try_from(bad).expect_err("above 2^53");
        assert!(e.contains("2^53"), "{e}");
        let full = Histogram::try_from(Sparse {
            buckets: vec![(3, MOST_VALUES)],
            total: MOST_VALUES,
            max: 1.0,
            sum: 1.0,
        })
        .expect("at the bound");
        let mut merged = full.clone();
        for _ in 0..(1 << 11) {
            merged.merge(&full);
        }
        assert_eq!(merged.count(), u64::MAX);
    }
}
