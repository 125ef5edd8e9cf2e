//! Value parsers shared by every subcommand: each numeric option is checked when it is parsed,
//! and a bad value is refused with the option's valid range in the message, so no command ever
//! starts on a NaN tolerance, a negative angle or a count that cannot be allocated.
//!
//! Counts are bounded well below what would overflow a size or exhaust memory; the memory a
//! job needs is checked separately, before it is allocated ([`vestim::resources`]).

use std::ops::RangeInclusive;

/// Largest number of BFGS iterations per network.
pub const MAX_EPOCHS: usize = 1_000_000;
/// Largest number of restarts (initialisations) per size or estimator.
pub const MAX_RESTARTS: usize = 10_000;
/// Largest hidden layer (the network layout's own bound).
pub const MAX_HIDDEN: usize = vestim::nn::layout::MAX_HIDDEN;
/// Largest number of noise draws per sweep level, and of training seeds.
pub const MAX_SEEDS: usize = 10_000;

fn parse_float(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}` is not a number"))?;
    if !v.is_finite() {
        return Err(format!("`{s}` is not a finite number"));
    }
    Ok(v)
}

fn parse_count(s: &str) -> Result<usize, String> {
    let t = s.trim();
    if t.starts_with('-') {
        return Err(format!("`{s}` is negative"));
    }
    t.parse::<u64>()
        .map_err(|_| format!("`{s}` is not a whole number"))
        .and_then(|v| usize::try_from(v).map_err(|_| format!("`{s}` is too large")))
}

/// A whole number in `range`.
pub fn count_in(s: &str, range: RangeInclusive<usize>) -> Result<usize, String> {
    let v =
        parse_count(s).map_err(|e| format!("{e}; expected {}..={}", range.start(), range.end()))?;
    if !range.contains(&v) {
        return Err(format!(
            "{v} is out of range; expected a whole number in {}..={}",
            range.start(),
            range.end()
        ));
    }
    Ok(v)
}

/// A finite number `lo <= v <= hi` (`lo < v` when `open_lo`, `v < hi` when `open_hi`).
pub fn float_in(s: &str, lo: f64, hi: f64, open_lo: bool, open_hi: bool) -> Result<f64, String> {
    let range = format!(
        "{}{lo}, {}{}",
        if open_lo { "(" } else { "[" },
        if hi.is_infinite() {
            "inf".to_string()
        } else {
            hi.to_string()
        },
        if open_hi || hi.is_infinite() {
            ")"
        } else {
            "]"
        }
    );
    let v = parse_float(s).map_err(|e| format!("{e}; expected a value in {range}"))?;
    let ok_lo = if open_lo { v > lo } else { v >= lo };
    let ok_hi = if open_hi { v < hi } else { v <= hi };
    if !(ok_lo && ok_hi) {
        return Err(format!("{v} is out of range; expected a value in {range}"));
    }
    Ok(v)
}

macro_rules! counts {
    ($($(#[$m:meta])* $name:ident: $lo:expr, $hi:expr;)*) => {$(
        $(#[$m])*
        pub fn $name(s: &str) -> Result<usize, String> {
            count_in(s, $lo..=$hi)
        }
    )*};
}

macro_rules! floats {
    ($($(#[$m:meta])* $name:ident: $lo:expr, $hi:expr, $open_lo:expr, $open_hi:expr;)*) => {$(
        $(#[$m])*
        pub fn $name(s: &str) -> Result<f64, String> {
            float_in(s, $lo, $hi, $open_lo, $open_hi)
        }
    )*};
}

counts! {
    /// BFGS iterations: 1..=1e6.
    epochs: 1, MAX_EPOCHS;
    /// Validation failures in a row: 1..=1e6.
    max_fail: 1, MAX_EPOCHS;
    /// Restarts: 1..=10000.
    restarts: 1, MAX_RESTARTS;
    /// Hidden units: 1..=MAX_HIDDEN.
    hidden: 1, MAX_HIDDEN;
    /// Networks per batch (0: the whole shard): 0..=1e6.
    chunk: 0, 1_000_000;
    /// Log every n-th step: 1..=1000 (1 ms to 1 s).
    log_every: 1, 1_000;
    /// Trim floor (0: none): 0..=1e6 samples.
    gap: 0, 1_000_000;
    /// Noise draws per level: 1..=10000.
    draws: 1, MAX_SEEDS;
}

floats! {
    /// A non-negative finite number (loss goals, gradient norms).
    non_negative: 0.0, f64::INFINITY, false, true;
    /// Seconds between checkpoints: 0 to one day.
    checkpoint: 0.0, 86_400.0, false, false;
    /// A size-rule tolerance: a fraction in [0, 10].
    tolerance: 0.0, 10.0, false, false;
    /// A held-out share in [0, 1).
    share: 0.0, 1.0, false, true;
    /// Road friction scale: (0, 2].
    friction: 0.0, 2.0, true, false;
    /// Speed scale: (0, 3].
    speed_scale: 0.0, 3.0, true, false;
    /// Mass scale: [0.5, 3].
    mass_scale: 0.5, 3.0, false, false;
    /// CoG raise in metres: [-0.3, 0.5].
    cog_raise: -0.3, 0.5, false, false;
    /// Jerk in m/s^3: (0, 1000].
    jerk: 0.0, 1000.0, true, false;
    /// A steering angle in degrees: [0, 90].
    angle_deg: 0.0, 90.0, false, false;
    /// Trim step on range-normalised inputs: [0, 1].
    trim_step: 0.0, 1.0, false, false;
    /// A noise level in percent: [0, 100].
    percent: 0.0, 100.0, false, false;
}

/// A seed: any whole number from 0 to 2^64 - 1.
pub fn seed(s: &str) -> Result<u64, String> {
    s.trim().parse::<u64>().map_err(|_| {
        format!(
            "`{s}` is not a seed; expected a whole number in 0..={}",
            u64::MAX
        )
    })
}

/// The training seeds of `--seeds`: a count of consecutive seeds from `--seed`, or the seeds
/// themselves.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Seeds {
    /// `K`: `K` seeds from `--seed` on (`--seed`, `--seed` + 1, ...).
    Count(usize),
    /// `A..B` (inclusive) or `A,B,C`: exactly these seeds.
    List(Vec<u64>),
}

impl Seeds {
    /// The seeds, with `base` the value of `--seed`; a count that would go past the largest
    /// seed is an error (it never wraps to 0).
    pub fn resolve(&self, base: u64) -> Result<Vec<u64>, String> {
        match self {
            Seeds::Count(k) => (0..*k as u64)
                .map(|i| {
                    base.checked_add(i).ok_or_else(|| {
                        format!(
                            "--seeds {k} from --seed {base} goes past the largest seed {}; give a smaller --seed or the seeds themselves (--seeds A..B)",
                            u64::MAX
                        )
                    })
                })
                .collect(),
            Seeds::List(v) => Ok(v.clone()),
        }
    }
}

/// Parses `--seeds`: `K` (1..=10000 consecutive seeds from `--seed`), `A..B` (every seed from A
/// to B inclusive, at most 10000) or `A,B,C` (distinct seeds).
pub fn seeds(s: &str) -> Result<Seeds, String> {
    let t = s.trim();
    let how = "expected K (that many seeds from --seed on, 1..=10000), a range A..B or a list A,B,C, e.g. --seeds 5, --seeds 1..5 or --seeds 1,7,42";
    if let Some((a, b)) = t.split_once("..") {
        if a.trim().is_empty() || b.trim().is_empty() {
            return Err(format!("`{s}` is a range without both ends; {how}"));
        }
        let (a, b) = (
            seed(a).map_err(|e| format!("{e}; {how}"))?,
            seed(b).map_err(|e| format!("{e}; {how}"))?,
        );
        if b < a {
            return Err(format!("`{s}` is an empty range ({b} < {a}); {how}"));
        }
        if b - a >= MAX_SEEDS as u64 {
            return Err(format!(
                "`{s}` has {} seeds; at most {MAX_SEEDS}",
                (b - a).saturating_add(1)
            ));
        }
        return Ok(Seeds::List((a..=b).collect()));
    }
    if t.contains(',') {
        let mut v: Vec<u64> = Vec::new();
        for part in t.split(',') {
            let x = seed(part).map_err(|e| format!("{e}; {how}"))?;
            if v.contains(&x) {
                return Err(format!("`{s}` lists seed {x} twice; give each seed once"));
            }
            v.push(x);
        }
        if v.len() > MAX_SEEDS {
            return Err(format!("`{s}` has {} seeds; at most {MAX_SEEDS}", v.len()));
        }
        return Ok(Seeds::List(v));
    }
    count_in(t, 1..=MAX_SEEDS)
        .map(Seeds::Count)
        .map_err(|e| format!("{e}; {how}"))
}

/// The three shares of `--split T,V,E` in percent, each in [0, 100], summing to 100.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Split(pub [f64; 3]);

impl std::fmt::Display for Split {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{},{},{}", self.0[0], self.0[1], self.0[2])
    }
}

/// Parses `--split T,V,E`.
pub fn split(s: &str) -> Result<Split, String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 3 {
        return Err(format!(
            "`{s}` has {} values; expected three percentages T,V,E (training, validation, test) summing to 100, e.g. 70,15,15",
            parts.len()
        ));
    }
    let mut v = [0.0; 3];
    for (slot, p) in v.iter_mut().zip(&parts) {
        *slot = percent(p)?;
    }
    let sum: f64 = v.iter().sum();
    if (sum - 100.0).abs() > 1e-9 {
        return Err(format!(
            "{s} sums to {sum}; the three percentages must sum to 100, e.g. 70,15,15"
        ));
    }
    if v[0] == 0.0 {
        return Err(format!(
            "{s} leaves no rows for training; the first share must be above 0"
        ));
    }
    Ok(Split(v))
}

/// A hidden-size list (`1..60`, `1..60:5`, `19,40`) with every size in 1..=MAX_HIDDEN.
pub fn hidden_list(s: &str) -> Result<String, String> {
    vestim::experiments::scan::parse_hidden(s)
        .map(|_| s.to_string())
        .map_err(|e| format!("{e}; every size must be in 1..={MAX_HIDDEN}"))
}

/// Refuses an empty name or one listed twice in a comma-separated option.
pub fn distinct_names(option: &str, names: &[String]) -> anyhow::Result<()> {
    if names.is_empty() || names.iter().any(|n| n.trim().is_empty()) {
        anyhow::bail!(
            "{option} needs one or more names separated by commas, e.g. `{option} ax,ay` (an empty name was given)"
        );
    }
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            anyhow::bail!("{option} lists `{n}` twice; name each column once");
        }
    }
    Ok(())
}

/// A training set: `paper`, `extended` or a training-set TOML file, loaded and checked (ranges,
/// manoeuvres, and that it keeps every test held out) when the option is parsed.
pub fn training_set(s: &str) -> Result<vestim::experiments::training_set::TrainingSet, String> {
    vestim::experiments::training_set::TrainingSet::resolve(s.trim()).map_err(|e| {
        format!("{e}; give `paper` (the paper's slalom and velocity profile), `extended` (assets/training_sets/extended.toml) or a training-set file")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_are_in_the_messages() {
        assert!(checkpoint("inf").unwrap_err().contains("[0, 86400]"));
        assert!(tolerance("NaN").unwrap_err().contains("finite"));
        assert!(restarts("18446744073709551615")
            .unwrap_err()
            .contains("1..=10000"));
        assert!(angle_deg("-5").unwrap_err().contains("[0, 90]"));
        assert!(split("80,30,10").unwrap_err().contains("sums to 120"));
        assert_eq!(split("70,15,15").unwrap(), Split([70.0, 15.0, 15.0]));
        assert_eq!(draws("3").unwrap(), 3);
        assert!(draws("0").is_err());
    }

    #[test]
    fn seeds_are_a_count_from_the_seed_a_range_or_a_list() {
        assert_eq!(seeds("5").unwrap(), Seeds::Count(5));
        assert_eq!(seeds("5").unwrap().resolve(3).unwrap(), vec![3, 4, 5, 6, 7]);
        assert_eq!(seeds("4..6").unwrap().resolve(100).unwrap(), vec![4, 5, 6]);
        assert_eq!(seeds("9,2,40").unwrap().resolve(1).unwrap(), vec![9, 2, 40]);
        assert_eq!(
            seeds("1").unwrap().resolve(u64::MAX).unwrap(),
            vec![u64::MAX]
        );
        let e = seeds("2").unwrap().resolve(u64::MAX).unwrap_err();
        assert!(e.contains("goes past the largest seed"), "{e}");
        assert!(seeds("0").unwrap_err().contains("1..=10000"));
        assert!(seeds("6..4").unwrap_err().contains("empty range"));
        assert!(seeds("3,3").unwrap_err().contains("twice"));
        assert!(seeds("0..10000").unwrap_err().contains("at most 10000"));
        assert!(seeds("a..b").unwrap_err().contains("not a seed"));
    }
}

/// `--arch` of `vestim train` and `vestim scan`: the network's connections.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ArchArg {
    /// The paper's network: inputs -> tanh hidden layer -> linear output.
    Mlp,
    /// The same plus direct linear input-to-output weights (MATLAB's cascadeforwardnet):
    /// outside the training data the estimate continues along a plane instead of going flat.
    Cascade,
}

impl From<ArchArg> for vestim::nn::Arch {
    fn from(a: ArchArg) -> Self {
        match a {
            ArchArg::Mlp => vestim::nn::Arch::Mlp,
            ArchArg::Cascade => vestim::nn::Arch::Cascade,
        }
    }
}
