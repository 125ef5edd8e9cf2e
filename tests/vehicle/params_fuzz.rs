//! Random and mutated vehicle TOML fed to the parser and validator: a clear error or a valid
//! car, never a panic.

use crate::nn::model_fuzz::{mutate, mutations};
use proptest::prelude::*;
use vestim::vehicle::params::E30_325I_TOML;
use vestim::vehicle::VehicleParams;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn mutated_vehicle_files_never_panic(edits in mutations()) {
        let text = mutate(E30_325I_TOML, &edits);
        if let Ok(car) = VehicleParams::from_toml_str(&text, "fuzz.toml") {
            prop_assert!(car.validate().is_ok());
        }
    }

    #[test]
    fn numbers_anywhere_never_panic(value in prop_oneof![
        Just("nan".to_string()), Just("inf".to_string()), Just("-inf".to_string()),
        Just("1e308".to_string()), Just("-0.0".to_string()), any::<f64>().prop_map(|v| format!("{v:e}")),
    ], line in any::<usize>()) {
        // Replace the value of one `key = number` line.
        let lines: Vec<&str> = E30_325I_TOML.lines().collect();
        let numeric: Vec<usize> = (0..lines.len())
            .filter(|&i| lines[i].split('=').nth(1).is_some_and(|v| v.trim().starts_with(|c: char| c.is_ascii_digit() || c == '-')))
            .collect();
        let i = numeric[line % numeric.len()];
        let key = lines[i].split('=').next().unwrap();
        let mut out: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        out[i] = format!("{key}= {value}");
        let _ = VehicleParams::from_toml_str(&out.join("\n"), "fuzz.toml");
    }
}
