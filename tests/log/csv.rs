//! The CSV log format over random logs: what is written reads back bit for bit.

use crate::common::strategies::log;
use proptest::prelude::*;
use vestim::log::Log;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn csv_round_trips_names_units_and_every_bit(l in log(40)) {
        let mut bytes = Vec::new();
        l.write_csv_to(&mut bytes).unwrap();
        let back = Log::read_csv_from(bytes.as_slice(), std::path::Path::new("random.csv")).unwrap();
        prop_assert_eq!(back.len(), l.len());
        prop_assert_eq!(back.channels().len(), l.channels().len());
        for (i, (a, b)) in l.channels().iter().zip(back.channels()).enumerate() {
            prop_assert_eq!(&a.name, &b.name);
            prop_assert_eq!(&a.unit, &b.unit);
            let bits = |log: &Log| log.column_at(i).iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&l), bits(&back));
        }
    }
}
