//! The error of a validated setter: which setting, the value refused, and the rule it breaks.
//! Every settings type (the optimiser's, the data division's) reports through it.

/// A setting outside its valid range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid setting {name} = {value}: {rule}")]
pub struct SettingError {
    /// The setting.
    pub name: &'static str,
    /// The rejected value, formatted.
    pub value: String,
    /// What a valid value looks like.
    pub rule: &'static str,
}

impl SettingError {
    /// The setting `name` refused `value`, which breaks `rule` ("a finite value > 0").
    pub fn new(name: &'static str, value: impl std::fmt::Display, rule: &'static str) -> Self {
        Self {
            name,
            value: value.to_string(),
            rule,
        }
    }
}
