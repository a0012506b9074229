//! Split assignment by family (docs/CONVENTIONS.md §8: train/valid/test 14:3:3 from disjoint
//! source clips).
//!
//! A *family* is everything derived from one source: one recording (or one group of
//! recordings joined into a sample), one TTS voice, one synthesis setting. Whole families
//! go to one split, so no source, speaker or setting leaks across splits.
//!
//! Method, per class and separately for each pool of families (the corpus builder pools
//! recorded vs generated and, within each, full-band vs band-limited families): the families are
//! put in a seeded pseudo-random order (a hash of seed and name). With 3 or more
//! families the smallest one goes to valid and the next smallest to test (ties: hash
//! order); then each next family goes to the split furthest below its 14:3:3 share of the
//! clips assigned so far (ties: train, valid, test). With 2 families: one train, one
//! test; with 1: train. Real families are never moved to fill a gap left by synthetic ones.

use std::collections::BTreeMap;

use super::Split;
use crate::rng::hash_str;

/// Shares of train, valid, test (14:3:3).
pub const SHARES: [f64; 3] = [14.0 / 20.0, 3.0 / 20.0, 3.0 / 20.0];

/// Assigns each family (name, number of clips it holds) to a split. Names must be unique;
/// a repeated name keeps its first assignment.
pub fn assign(families: &[(String, usize)], seed: u64) -> BTreeMap<String, Split> {
    let mut order: Vec<&(String, usize)> = families.iter().collect();
    order.sort_by_key(|(name, _)| (hash_str(&format!("{seed}/{name}")), name.clone()));
    order.dedup_by(|a, b| a.0 == b.0);
    let n = order.len();
    if n >= 3 {
        // Valid and test first get the two smallest families (ties: hash order), so that a
        // small set keeps most of its clips for training.
        let mut by_size: Vec<usize> = (0..n).collect();
        by_size.sort_by_key(|&i| (order[i].1, i));
        let (a, b) = (by_size[0].min(by_size[1]), by_size[0].max(by_size[1]));
        let second = order.remove(b);
        let first = order.remove(a);
        let (v, t) = if by_size[0] == a { (first, second) } else { (second, first) };
        order.insert(0, t);
        order.insert(0, v);
    }
    let mut out = BTreeMap::new();
    let mut counts = [0usize; 3];
    for (i, (name, size)) in order.into_iter().enumerate() {
        if out.contains_key(name) {
            continue;
        }
        let s = if n >= 3 && i == 0 {
            1
        } else if n >= 3 && i == 1 {
            2
        } else if n == 2 {
            if i == 0 {
                0
            } else {
                2
            }
        } else {
            let total = (counts.iter().sum::<usize>() + size) as f64;
            let mut best = 0;
            let mut best_def = f64::NEG_INFINITY;
            for k in 0..3 {
                let def = SHARES[k] * total - counts[k] as f64;
                if def > best_def + 1e-9 {
                    best_def = def;
                    best = k;
                }
            }
            best
        };
        counts[s] += size;
        out.insert(name.clone(), Split::ALL[s]);
    }
    out
}

/// Clips per split under an assignment: `[train, valid, test]`.
pub fn counts(families: &[(String, usize)], assignment: &BTreeMap<String, Split>) -> [usize; 3] {
    let mut c = [0usize; 3];
    for (name, size) in families {
        if let Some(s) = assignment.get(name) {
            c[Split::ALL.iter().position(|x| x == s).unwrap_or(0)] += size;
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fams(n: usize, size: usize) -> Vec<(String, usize)> {
        (0..n).map(|i| (format!("fam{i}"), size)).collect()
    }

    #[test]
    fn shares_are_close_to_14_3_3() {
        let f = fams(40, 3);
        let a = assign(&f, 1);
        let c = counts(&f, &a);
        assert_eq!(c.iter().sum::<usize>(), 120);
        assert!((c[0] as i64 - 84).abs() <= 3, "{c:?}");
        assert!((c[1] as i64 - 18).abs() <= 3, "{c:?}");
        assert!((c[2] as i64 - 18).abs() <= 3, "{c:?}");
    }

    #[test]
    fn every_family_in_exactly_one_split_and_deterministic() {
        let f = fams(25, 2);
        let a = assign(&f, 9);
        assert_eq!(a.len(), 25);
        assert_eq!(a, assign(&f, 9));
        // Another seed gives another (valid) assignment.
        assert_ne!(a, assign(&f, 10));
    }

    #[test]
    fn small_sets_keep_the_big_family_for_training() {
        let f = vec![("big".to_string(), 3), ("mid".to_string(), 2), ("one".to_string(), 1)];
        let a = assign(&f, 5);
        assert_eq!(a["big"], Split::Train);
        assert_eq!(a["one"], Split::Valid);
        assert_eq!(a["mid"], Split::Test);
    }

    #[test]
    fn small_sets_follow_the_documented_rule() {
        let one = assign(&fams(1, 1), 0);
        assert_eq!(one.values().copied().collect::<Vec<_>>(), vec![Split::Train]);
        let two = assign(&fams(2, 1), 0);
        let mut v: Vec<Split> = two.values().copied().collect();
        v.sort();
        assert_eq!(v, vec![Split::Train, Split::Test]);
        let three = assign(&fams(3, 1), 0);
        let mut v: Vec<Split> = three.values().copied().collect();
        v.sort();
        assert_eq!(v, vec![Split::Train, Split::Valid, Split::Test]);
    }
}
