//! proptest strategies shared by the property tests: network shapes, parameter vectors, sample
//! sets and logs.

use proptest::prelude::*;
use vestim::log::{ChannelInfo, Log};
use vestim::nn::layout::MAX_INPUTS;
use vestim::nn::Layout;

/// A network shape: 1 to `MAX_INPUTS` inputs, 1 to `max_hidden` hidden units.
pub fn layout(max_hidden: usize) -> impl Strategy<Value = Layout> {
    (1..=MAX_INPUTS, 1..=max_hidden).prop_map(|(i, h)| Layout::new(i, h).unwrap())
}

/// Parameters of `layout` in `[-scale, scale]`.
pub fn params(layout: Layout, scale: f64) -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::vec(-scale..scale, layout.len())
}

/// A shape with its parameters.
pub fn network(max_hidden: usize) -> impl Strategy<Value = (Layout, Vec<f64>)> {
    layout(max_hidden).prop_flat_map(|l| (Just(l), params(l, 2.0)))
}

/// `1..=max_n` samples of `inputs` inputs in `[-3, 3]`, sample-major, with targets.
pub fn samples(inputs: usize, max_n: usize) -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    (1..=max_n).prop_flat_map(move |n| {
        (
            proptest::collection::vec(-3.0..3.0f64, n * inputs),
            proptest::collection::vec(-3.0..3.0f64, n),
        )
    })
}

/// A log of 1 to 4 channels (a time channel first) and 0 to `max_rows` rows of finite values,
/// of any magnitude and sign.
pub fn log(max_rows: usize) -> impl Strategy<Value = Log> {
    let value = prop_oneof![
        -1e6..1e6f64,
        Just(0.0),
        Just(-0.0),
        any::<f64>().prop_filter("finite", |v| v.is_finite()),
    ];
    (1usize..=3, 0..=max_rows).prop_flat_map(move |(extra, rows)| {
        proptest::collection::vec(proptest::collection::vec(value.clone(), rows), extra).prop_map(
            move |cols| {
                let mut infos = vec![ChannelInfo::new("t", "s", "time")];
                let mut columns = vec![(0..rows).map(|k| k as f64 * 0.01).collect::<Vec<_>>()];
                for (k, c) in cols.into_iter().enumerate() {
                    infos.push(ChannelInfo::new(&format!("c{k}"), "m/s^2", "a channel"));
                    columns.push(c);
                }
                Log::from_columns(infos, columns).unwrap()
            },
        )
    })
}
