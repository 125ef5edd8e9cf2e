//! Random and mutated manoeuvre TOML fed to the parser: a clear error or a valid manoeuvre,
//! never a panic.

use crate::nn::model_fuzz::{mutate, mutations};
use proptest::prelude::*;
use vestim::sim::manoeuvre::BUILTIN;
use vestim::sim::Manoeuvre;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn mutated_manoeuvre_files_never_panic(which in 0..BUILTIN.len(), edits in mutations()) {
        let text = mutate(BUILTIN[which].1, &edits);
        if let Ok(m) = Manoeuvre::from_toml_str(&text, "fuzz.toml") {
            prop_assert!(m.validate().is_ok());
        }
    }

    #[test]
    fn random_text_never_panics(text in "\\PC{0,200}") {
        let _ = Manoeuvre::from_toml_str(&text, "fuzz.toml");
        let _ = vestim::vehicle::VehicleParams::from_toml_str(&text, "fuzz.toml");
    }
}
