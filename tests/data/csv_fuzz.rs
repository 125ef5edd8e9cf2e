//! Random and mutated CSV logs fed to the log reader (what every command reads data with): a
//! clear error or a log of finite numbers, never a panic. (The reader is `vestim::log`; its
//! tests folder belongs to the log work, so these live with the data pipeline that uses it.)

use crate::nn::model_fuzz::{mutate, mutations};
use proptest::prelude::*;
use std::path::Path;
use vestim::log::Log;

fn valid_csv() -> String {
    let mut s = String::from("t [s],ax [m/s^2],ay [m/s^2],fz_fl [N],plain\n");
    for k in 0..20 {
        let t = k as f64 * 0.01;
        s.push_str(&format!(
            "{t},{},{},{},{k}\n",
            t.sin(),
            -t.cos(),
            3000.0 + 10.0 * t
        ));
    }
    s
}

fn read(text: &str) -> Result<Log, vestim::log::LogError> {
    Log::read_csv_from(text.as_bytes(), Path::new("fuzz.csv"))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn mutated_logs_never_panic(edits in mutations()) {
        let text = mutate(&valid_csv(), &edits);
        if let Ok(log) = read(&text) {
            for i in 0..log.channels().len() {
                // What a command does next with a log it read.
                let _ = log.column_at(i).iter().sum::<f64>();
            }
            let _ = log.column("ax");
        }
    }

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let _ = Log::read_csv_from(&bytes[..], Path::new("fuzz.csv"));
    }

    #[test]
    fn header_cells_of_any_shape_never_panic(cells in prop::collection::vec("[a-z_ \\[\\]/^0-9]{0,12}", 1..6)) {
        let header = cells.join(",");
        let row = vec!["1"; cells.len()].join(",");
        let _ = read(&format!("{header}\n{row}\n"));
    }
}
