//! Sequence-level train / validation / test split.
//!
//! Whole sequences go to one split, so no frame of a test sequence (its subject, its motion) is
//! seen in training. Two ways to say it:
//! - **by ratio** (default 0.8 / 0.1 / 0.1): sequences are ordered by a stable hash of their name
//!   (FNV-1a), so a sequence's split does not depend on which other sequences exist, nor on the
//!   machine; the first `round(n * test)` go to test, the next `round(n * val)` to validation,
//!   the rest to train. With three or more sequences, a non-zero ratio gets at least one
//!   sequence; with two, validation is left empty (one train, one test); one sequence trains.
//! - **by name**: `train`, `val`, `test` lists. Every name must exist and be listed once; when
//!   `train` is empty it takes every sequence not listed elsewhere.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// How to split (the `[data.split]` config table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SplitSpec {
    /// Train, validation, test fractions; used when no names are given.
    pub ratios: [f64; 3],
    pub train: Vec<String>,
    pub val: Vec<String>,
    pub test: Vec<String>,
}

impl Default for SplitSpec {
    fn default() -> Self {
        SplitSpec { ratios: [0.8, 0.1, 0.1], train: Vec::new(), val: Vec::new(), test: Vec::new() }
    }
}

/// Sequence indices of each split, each sorted.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Split {
    pub train: Vec<usize>,
    pub val: Vec<usize>,
    pub test: Vec<usize>,
}

/// Splits the sequences called `names` (index = sequence index).
pub fn split_sequences(names: &[String], spec: &SplitSpec) -> Result<Split> {
    let by_name = !(spec.train.is_empty() && spec.val.is_empty() && spec.test.is_empty());
    let mut split = if by_name { by_names(names, spec)? } else { by_ratio(names, spec.ratios)? };
    split.train.sort_unstable();
    split.val.sort_unstable();
    split.test.sort_unstable();
    if split.train.is_empty() {
        return Err(Error::EmptySplit {
            msg: format!("the training split is empty ({} sequences)", names.len()),
            hint: None,
        });
    }
    Ok(split)
}

fn by_names(names: &[String], spec: &SplitSpec) -> Result<Split> {
    let mut owner: Vec<Option<&str>> = vec![None; names.len()];
    let mut lists: [Vec<usize>; 3] = Default::default();
    for (li, (key, list)) in
        [("train", &spec.train), ("val", &spec.val), ("test", &spec.test)].into_iter().enumerate()
    {
        for n in list {
            let i = names.iter().position(|s| s == n).ok_or_else(|| Error::Config {
                key: format!("data.split.{key}"),
                msg: format!("no sequence named `{n}` (have: {})", names.join(", ")),
            })?;
            if let Some(prev) = owner[i] {
                return Err(Error::Config {
                    key: format!("data.split.{key}"),
                    msg: format!("`{n}` is already in `{prev}`"),
                });
            }
            owner[i] = Some(key);
            lists[li].push(i);
        }
    }
    let [mut train, val, test] = lists;
    if spec.train.is_empty() {
        train = (0..names.len()).filter(|&i| owner[i].is_none()).collect();
    }
    Ok(Split { train, val, test })
}

fn by_ratio(names: &[String], ratios: [f64; 3]) -> Result<Split> {
    if ratios.iter().any(|r| !r.is_finite() || *r < 0.0) || ratios[0] <= 0.0 {
        return Err(Error::Config {
            key: "data.split.ratios".into(),
            msg: format!("{ratios:?}: expected non-negative fractions with train > 0"),
        });
    }
    let total: f64 = ratios.iter().sum();
    let [_, rv, rt] = ratios.map(|r| r / total);
    let n = names.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| (fnv1a(names[i].as_bytes()), i));
    let count = |r: f64| -> usize {
        if r == 0.0 {
            0
        } else {
            ((n as f64 * r).round() as usize).max(1)
        }
    };
    let (n_test, n_val) = match n {
        0 | 1 => (0, 0),
        2 => (count(rt).min(1), 0),
        _ => (count(rt), count(rv)),
    };
    let (n_test, n_val) = if n_test + n_val >= n {
        (n_test.min(n - 1), (n - 1 - n_test.min(n - 1)).min(n_val))
    } else {
        (n_test, n_val)
    };
    Ok(Split {
        test: order[..n_test].to_vec(),
        val: order[n_test..n_test + n_val].to_vec(),
        train: order[n_test + n_val..].to_vec(),
    })
}

/// 64-bit FNV-1a: a fixed, portable hash (std's hasher may change between Rust releases).
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("seq_{i:03}")).collect()
    }

    #[test]
    fn ratio_split_is_roughly_80_10_10_and_disjoint() {
        let s = split_sequences(&names(50), &SplitSpec::default()).unwrap();
        assert_eq!((s.train.len(), s.val.len(), s.test.len()), (40, 5, 5));
        let mut all: Vec<usize> = s.train.iter().chain(&s.val).chain(&s.test).copied().collect();
        all.sort();
        assert_eq!(all, (0..50).collect::<Vec<_>>());
    }

    #[test]
    fn ratio_split_does_not_depend_on_input_order() {
        let fwd = names(30);
        let mut rev = fwd.clone();
        rev.reverse();
        let a = split_sequences(&fwd, &SplitSpec::default()).unwrap();
        let b = split_sequences(&rev, &SplitSpec::default()).unwrap();
        let named = |s: &[usize], n: &[String]| -> Vec<String> {
            let mut v: Vec<String> = s.iter().map(|&i| n[i].clone()).collect();
            v.sort();
            v
        };
        assert_eq!(named(&a.test, &fwd), named(&b.test, &rev));
        assert_eq!(named(&a.val, &fwd), named(&b.val, &rev));
    }

    #[test]
    fn small_datasets() {
        let one = split_sequences(&names(1), &SplitSpec::default()).unwrap();
        assert_eq!((one.train.len(), one.val.len(), one.test.len()), (1, 0, 0));
        let two = split_sequences(&names(2), &SplitSpec::default()).unwrap();
        assert_eq!((two.train.len(), two.val.len(), two.test.len()), (1, 0, 1));
        let three = split_sequences(&names(3), &SplitSpec::default()).unwrap();
        assert_eq!((three.train.len(), three.val.len(), three.test.len()), (1, 1, 1));
    }

    #[test]
    fn by_name_with_remaining_to_train() {
        let spec = SplitSpec {
            test: vec!["seq_002".into()],
            val: vec!["seq_000".into()],
            ..SplitSpec::default()
        };
        let s = split_sequences(&names(4), &spec).unwrap();
        assert_eq!(s, Split { train: vec![1, 3], val: vec![0], test: vec![2] });
        let bad = SplitSpec { test: vec!["nope".into()], ..SplitSpec::default() };
        assert!(split_sequences(&names(4), &bad).unwrap_err().to_string().contains("nope"));
        let twice = SplitSpec {
            train: vec!["seq_001".into()],
            test: vec!["seq_001".into()],
            ..SplitSpec::default()
        };
        assert!(split_sequences(&names(4), &twice).is_err());
    }
}
