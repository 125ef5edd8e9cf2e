//! The seed statistics (src/metrics.rs): the median of per-seed figures, their minimum and
//! maximum, for odd and even numbers of seeds and in any order.

use proptest::prelude::*;
use vestim::metrics::{seed_stats, SeedStats};

#[test]
fn the_median_of_an_odd_number_of_seeds_is_the_middle_figure() {
    let s = seed_stats(&[4.6, 4.57, 5.04]).unwrap();
    assert_eq!(
        s,
        SeedStats {
            median: 4.6,
            min: 4.57,
            max: 5.04,
            seeds: 3
        }
    );
    assert_eq!(seed_stats(&[2.0]).unwrap().median, 2.0);
}

#[test]
fn the_median_of_an_even_number_of_seeds_is_the_mean_of_the_two_middle_ones() {
    let s = seed_stats(&[3.0, 1.0, 10.0, 2.0]).unwrap();
    assert_eq!((s.median, s.min, s.max, s.seeds), (2.5, 1.0, 10.0, 4));
    assert_eq!(seed_stats(&[1.0, 2.0]).unwrap().median, 1.5);
    // The mean would be 4: one bad seed does not drag the median.
    assert_eq!(s.worst(false), 10.0);
    assert_eq!(s.worst(true), 1.0);
}

#[test]
fn no_figure_or_a_nan_gives_no_statistics() {
    assert_eq!(seed_stats(&[]), None);
    assert_eq!(seed_stats(&[1.0, f64::NAN, 2.0]), None);
    assert_eq!(seed_stats(&[f64::INFINITY]), None);
}

proptest! {
    #[test]
    fn the_statistics_ignore_the_order_and_bracket_the_median(
        v in prop::collection::vec(-1e6..1e6_f64, 1..12), rot in 0usize..12,
    ) {
        let s = seed_stats(&v).unwrap();
        let mut w = v.clone();
        w.rotate_left(rot % v.len());
        w.reverse();
        prop_assert_eq!(seed_stats(&w).unwrap(), s);
        prop_assert!(s.min <= s.median && s.median <= s.max);
        prop_assert!(v.contains(&s.min) && v.contains(&s.max));
        // As many figures lie at or below the median as at or above it.
        let below = v.iter().filter(|x| **x <= s.median).count();
        let above = v.iter().filter(|x| **x >= s.median).count();
        prop_assert!(2 * below >= v.len() && 2 * above >= v.len());
    }
}
