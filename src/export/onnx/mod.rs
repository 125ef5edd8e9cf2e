//! The ONNX export: a [`Plan`] as one ONNX graph (opset [`OPSET`], IR version
//! [`IR_VERSION`]), in `double` or `float`.
//!
//! Every raw input is a graph input of shape `[N]` named after vestim's channel (`ax`,
//! `omega_fl`, ...); every output is a graph output of shape `[N]` named as `vestim
//! estimate`'s column (`fz_fl_est`, ..., `turning`). Units and descriptions are in each
//! input's and output's `doc_string` and `metadata_props` (`unit`), and in the model's
//! metadata (`unit:<name>` for every signal, and `vestim:signals`, a JSON list). The graph
//! does what [`Plan::evaluate`] does: features (`Sub`, `Abs`, `Max`, `Div`), per network
//! `Max`/`Min` (clamping), `Sub`/`Mul`/`Add` (normalisation), `MatMul`/`Add`/`Tanh`/`MatMul`/
//! `Add`, the output's denormalisation, `Sum`/`Div` for an ensemble's mean, and the slip
//! networks read the Fz networks' outputs.
//!
//! A dynamic plan (low-pass features, [`Plan::is_dynamic`]) has one more input, `state`
//! (`[N, S]`, [`Plan::state_size`]'s layout), and one more output, `state_next`: each of the
//! `N` rows is one stream of samples (one car), fed one sample per call in time order with
//! the last call's `state_next` (all zeros before a stream's first sample). The filter's step
//! is `Gather`, `Sub`, `Mul`, `Add`, and `Where` at a stream's first sample; a graph cannot
//! refuse a time step, so the caller keeps `t` increasing by at most each filter's
//! [`crate::data::features::LowPass::max_step`] (the C export and the FMU refuse it).
//!
//! Encoded with prost from the messages in [`proto`]. Pure: returns bytes.

pub mod proto;

use super::plan::{FeatureExpr, OutputKind, Plan, Signal, Source};
use prost::Message;
use proto::*;

/// The ONNX operator set the graphs use (ONNX 1.18; onnxruntime 1.22 and later).
pub const OPSET: i64 = 23;
/// The IR version that goes with [`OPSET`].
pub const IR_VERSION: i64 = 11;

/// Element type of an ONNX export.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Elem {
    /// `tensor(double)`.
    F64,
    /// `tensor(float)`.
    F32,
}

impl Elem {
    fn code(self) -> i32 {
        match self {
            Elem::F64 => DOUBLE,
            Elem::F32 => FLOAT,
        }
    }
}

struct Graph {
    elem: Elem,
    nodes: Vec<NodeProto>,
    init: Vec<TensorProto>,
}

impl Graph {
    fn node(&mut self, op: &str, inputs: &[&str], output: &str) -> String {
        self.node_attr(op, inputs, output, None)
    }

    fn node_attr(
        &mut self,
        op: &str,
        inputs: &[&str],
        output: &str,
        attr: Option<(&str, i64)>,
    ) -> String {
        self.nodes.push(NodeProto {
            input: inputs.iter().map(|s| s.to_string()).collect(),
            output: vec![output.to_string()],
            name: Some(format!("{op}:{output}")),
            op_type: Some(op.into()),
            attribute: attr
                .map(|(name, i)| AttributeProto {
                    name: Some(name.into()),
                    i: Some(i),
                    r#type: Some(ATTR_INT),
                })
                .into_iter()
                .collect(),
            ..Default::default()
        });
        output.to_string()
    }

    /// A constant `int64` scalar.
    fn index(&mut self, name: &str, value: i64) -> String {
        self.init.push(TensorProto {
            dims: vec![],
            data_type: Some(INT64),
            name: Some(name.into()),
            raw_data: Some(value.to_le_bytes().to_vec()),
            doc_string: None,
        });
        name.to_string()
    }

    /// A constant tensor of the export's element type.
    fn constant(&mut self, name: &str, dims: &[usize], values: &[f64]) -> String {
        let raw: Vec<u8> = match self.elem {
            Elem::F64 => values.iter().flat_map(|v| v.to_le_bytes()).collect(),
            Elem::F32 => values
                .iter()
                .flat_map(|&v| (v as f32).to_le_bytes())
                .collect(),
        };
        self.init.push(TensorProto {
            dims: dims.iter().map(|&d| d as i64).collect(),
            data_type: Some(self.elem.code()),
            name: Some(name.into()),
            raw_data: Some(raw),
            doc_string: None,
        });
        name.to_string()
    }
}

fn value_info(s: &Signal, elem: Elem) -> ValueInfoProto {
    ValueInfoProto {
        name: Some(s.name.clone()),
        r#type: Some(TypeProto {
            tensor_type: Some(TensorTypeProto {
                elem_type: Some(elem.code()),
                shape: Some(TensorShapeProto {
                    dim: vec![Dimension {
                        dim_value: None,
                        dim_param: Some("N".into()),
                    }],
                }),
            }),
        }),
        doc_string: Some(format!("[{}] {}", s.unit, s.description)),
        metadata_props: vec![entry("unit", &s.unit), entry("description", &s.description)],
    }
}

/// The name of a dynamic plan's state input (`[N, S]`, [`Plan::state_size`]) and output.
pub const STATE_IN: &str = "state";
/// The state after the sample, to feed back as [`STATE_IN`] with the next one.
pub const STATE_OUT: &str = "state_next";

fn state_info(name: &str, size: usize, elem: Elem, doc: &str) -> ValueInfoProto {
    ValueInfoProto {
        name: Some(name.into()),
        r#type: Some(TypeProto {
            tensor_type: Some(TensorTypeProto {
                elem_type: Some(elem.code()),
                shape: Some(TensorShapeProto {
                    dim: vec![
                        Dimension {
                            dim_value: None,
                            dim_param: Some("N".into()),
                        },
                        Dimension {
                            dim_value: Some(size as i64),
                            dim_param: None,
                        },
                    ],
                }),
            }),
        }),
        doc_string: Some(doc.into()),
        metadata_props: vec![],
    }
}

fn entry(k: &str, v: &str) -> StringStringEntryProto {
    StringStringEntryProto {
        key: Some(k.into()),
        value: Some(v.into()),
    }
}

/// The serialised ONNX model of `plan` in element type `elem`; `origin` (the model file) goes
/// into its documentation.
pub fn generate(plan: &Plan, elem: Elem, origin: &str) -> Vec<u8> {
    let mut g = Graph {
        elem,
        nodes: Vec::new(),
        init: Vec::new(),
    };
    g.init.push(TensorProto {
        dims: vec![1],
        data_type: Some(INT64),
        name: Some("axis_1".into()),
        raw_data: Some(1i64.to_le_bytes().to_vec()),
        doc_string: None,
    });
    let input = |a: usize| plan.inputs[a].name.clone();
    // A dynamic plan's state: each row of `state` is one stream's (Plan::state_size's layout).
    let state_size = plan.state_size();
    let mut next_state: Vec<String> = Vec::new();
    let mut started = String::new();
    let mut dt = String::new();
    if let Some(time) = plan.time_input() {
        let column = |g: &mut Graph, k: usize, name: &str| {
            let i = g.index(&format!("state:index{k}"), k as i64);
            g.node_attr("Gather", &[STATE_IN, &i], name, Some(("axis", 1)))
        };
        let t_last = column(&mut g, 0, "state:t");
        let seen = column(&mut g, 1, "state:seen");
        started = g.node_attr(
            "Cast",
            &[&seen],
            "state:started",
            Some(("to", i64::from(BOOL))),
        );
        dt = g.node("Sub", &[&input(time), &t_last], "state:dt");
        let shape = g.node("Shape", &[&input(time)], "state:shape");
        let one = g.constant("state:one", &[], &[1.0]);
        let ones = g.node("Expand", &[&one, &shape], "state:ones");
        next_state.push(input(time));
        next_state.push(ones);
    }
    let mut lp = 0;
    // Features, each a [N] tensor.
    let mut features: Vec<String> = Vec::new();
    for f in &plan.features {
        let name = match *f {
            FeatureExpr::LowPass {
                input: a, filter, ..
            } => {
                // The step of vestim::data::features::LowPass; at a stream's first sample the
                // filter starts at rest on its input. No step is refused here: feed samples in
                // time order, at most LowPass::max_step apart.
                let at = format!("feature:lowpass{lp}({})", input(a));
                let (y_at, v_at) = (2 + 2 * lp, 3 + 2 * lp);
                lp += 1;
                let iy = g.index(&format!("{at}:index_y"), y_at as i64);
                let iv = g.index(&format!("{at}:index_v"), v_at as i64);
                let y = g.node_attr(
                    "Gather",
                    &[STATE_IN, &iy],
                    &format!("{at}:y"),
                    Some(("axis", 1)),
                );
                let v = g.node_attr(
                    "Gather",
                    &[STATE_IN, &iv],
                    &format!("{at}:v"),
                    Some(("axis", 1)),
                );
                let (k1, k2) = filter.gains();
                let k1 = g.constant(&format!("{at}:k1"), &[], &[k1]);
                let k2 = g.constant(&format!("{at}:k2"), &[], &[k2]);
                let e = g.node("Sub", &[&input(a), &y], &format!("{at}:error"));
                let p = g.node("Mul", &[&k1, &e], &format!("{at}:spring"));
                let d = g.node("Mul", &[&k2, &v], &format!("{at}:damper"));
                let acc = g.node("Sub", &[&p, &d], &format!("{at}:rate_change"));
                let inc = g.node("Mul", &[&dt, &acc], &format!("{at}:rate_step"));
                let v1 = g.node("Add", &[&v, &inc], &format!("{at}:rate_stepped"));
                let dy = g.node("Mul", &[&dt, &v1], &format!("{at}:step"));
                let y1 = g.node("Add", &[&y, &dy], &format!("{at}:stepped"));
                let zero = g.constant(&format!("{at}:zero"), &[], &[0.0]);
                let v_out = g.node("Where", &[&started, &v1, &zero], &format!("{at}:rate_next"));
                let y_out = g.node("Where", &[&started, &y1, &input(a)], &at);
                next_state.push(y_out.clone());
                next_state.push(v_out);
                y_out
            }
            FeatureExpr::Input(a) => input(a),
            FeatureExpr::Difference(a, b) => {
                let out = format!("feature:{}-{}", input(a), input(b));
                g.node("Sub", &[&input(a), &input(b)], &out)
            }
            FeatureExpr::Ratio {
                numerator,
                denominator,
                floor,
            } => {
                let out = format!("feature:{}/{}", input(numerator), input(denominator));
                let abs = g.node("Abs", &[&input(denominator)], &format!("{out}:abs"));
                let fl = g.constant(&format!("{out}:floor"), &[], &[floor]);
                let den = g.node("Max", &[&abs, &fl], &format!("{out}:den"));
                g.node("Div", &[&input(numerator), &den], &out)
            }
        };
        features.push(name);
    }
    if state_size > 0 {
        let cols: Vec<String> = next_state
            .iter()
            .enumerate()
            .map(|(k, c)| g.node("Unsqueeze", &[c, "axis_1"], &format!("state:next{k}")))
            .collect();
        let refs: Vec<&str> = cols.iter().map(String::as_str).collect();
        g.node_attr("Concat", &refs, STATE_OUT, Some(("axis", 1)));
    }
    // Estimators, each a [N, 1] tensor.
    let mut estimates: Vec<String> = Vec::new();
    let mut columns: std::collections::HashMap<String, String> = Default::default();
    for e in &plan.estimators {
        let en = &e.name;
        let mut cols = Vec::new();
        for s in &e.sources {
            let col = match *s {
                Source::Feature(k) => {
                    let f = features[k].clone();
                    if let Some(c) = columns.get(&f) {
                        c.clone()
                    } else {
                        let c = g.node("Unsqueeze", &[&f, "axis_1"], &format!("{f}:column"));
                        columns.insert(f, c.clone());
                        c
                    }
                }
                Source::Estimator(k) => estimates[k].clone(),
            };
            cols.push(col);
        }
        let x = if cols.len() == 1 {
            cols[0].clone()
        } else {
            let refs: Vec<&str> = cols.iter().map(String::as_str).collect();
            g.node_attr("Concat", &refs, &format!("{en}:x"), Some(("axis", 1)))
        };
        let mut members = Vec::new();
        for (m, n) in e.nets.iter().enumerate() {
            let at = format!("{en}:net{m}");
            let (ni, nh) = (n.layout.inputs, n.layout.hidden);
            let mut u = x.clone();
            // A cascade's direct terms read the inputs normalised but unclamped: their own
            // node where the hidden layer's inputs are clamped.
            let mut u_direct = None;
            if n.norm.is_some() {
                let maps: Vec<[f64; 4]> = (0..ni).map(|i| n.input_map(i).expect("norm")).collect();
                let col = |j: usize| maps.iter().map(|r| r[j]).collect::<Vec<f64>>();
                let lo = g.constant(&format!("{at}:lo"), &[ni], &col(0));
                let gain = g.constant(&format!("{at}:gain"), &[ni], &col(2));
                let off = g.constant(&format!("{at}:offset"), &[ni], &col(3));
                let normalise = |g: &mut Graph, v: &str, names: [&str; 3]| {
                    let d = g.node("Sub", &[v, &lo], &format!("{at}:{}", names[0]));
                    let s = g.node("Mul", &[&d, &gain], &format!("{at}:{}", names[1]));
                    g.node("Add", &[&s, &off], &format!("{at}:{}", names[2]))
                };
                if n.layout.skips() > 0 && e.clamp {
                    u_direct = Some(normalise(
                        &mut g,
                        &u,
                        ["raw_shifted", "raw_scaled", "u_raw"],
                    ));
                }
                if e.clamp {
                    let hi = g.constant(&format!("{at}:hi"), &[ni], &col(1));
                    let a = g.node("Max", &[&u, &lo], &format!("{at}:above_lo"));
                    u = g.node("Min", &[&a, &hi], &format!("{at}:clamped"));
                }
                u = normalise(&mut g, &u, ["shifted", "scaled", "u"]);
            }
            let u_direct = u_direct.unwrap_or_else(|| u.clone());
            let p = &n.params;
            let l = n.layout;
            // W1 transposed to [I, H] so that U [N, I] x W1t gives [N, H].
            let w1t: Vec<f64> = (0..ni)
                .flat_map(|i| (0..nh).map(move |h| p[l.w1_at(h, i)]))
                .collect();
            let w1 = g.constant(&format!("{at}:w1"), &[ni, nh], &w1t);
            let b1 = g.constant(&format!("{at}:b1"), &[nh], &p[l.b1()..l.b1() + nh]);
            let w2 = g.constant(&format!("{at}:w2"), &[nh, 1], &p[l.w2()..l.w2() + nh]);
            let b2 = g.constant(&format!("{at}:b2"), &[1], &p[l.b2()..=l.b2()]);
            let z = g.node("MatMul", &[&u, &w1], &format!("{at}:w1u"));
            let z = g.node("Add", &[&z, &b1], &format!("{at}:pre"));
            let a = g.node("Tanh", &[&z], &format!("{at}:hidden"));
            let y = g.node("MatMul", &[&a, &w2], &format!("{at}:w2h"));
            let mut y = g.node("Add", &[&y, &b2], &format!("{at}:y"));
            if l.skips() > 0 {
                let wl = g.constant(&format!("{at}:wl"), &[ni, 1], &p[l.skip()..]);
                let d = g.node("MatMul", &[&u_direct, &wl], &format!("{at}:direct"));
                y = g.node("Add", &[&y, &d], &format!("{at}:y_cascade"));
            }
            if let Some([lo, gain, off]) = n.output_map() {
                let c_off = g.constant(&format!("{at}:out_offset"), &[1], &[off]);
                let c_gain = g.constant(&format!("{at}:out_gain"), &[1], &[gain]);
                let c_lo = g.constant(&format!("{at}:out_lo"), &[1], &[lo]);
                let s = g.node("Add", &[&y, &c_off], &format!("{at}:out_shifted"));
                let s = g.node("Div", &[&s, &c_gain], &format!("{at}:out_scaled"));
                y = g.node("Add", &[&s, &c_lo], &format!("{at}:estimate"));
            }
            members.push(y);
        }
        let mut est = if members.is_empty() {
            // The physical structure alone: it adds to zeros of shape [N, 1].
            let ni = e.sources.len();
            let z = g.constant(&format!("{en}:zero"), &[ni, 1], &vec![0.0; ni]);
            g.node("MatMul", &[&x, &z], &format!("{en}:zeros"))
        } else if members.len() == 1 {
            members.remove(0)
        } else {
            let refs: Vec<&str> = members.iter().map(String::as_str).collect();
            let s = g.node("Sum", &refs, &format!("{en}:sum"));
            let k = g.constant(&format!("{en}:count"), &[1], &[e.nets.len() as f64]);
            g.node("Div", &[&s, &k], &format!("{en}:mean"))
        };
        if let Some(ph) = &e.physics {
            // The grey-box structure on the raw inputs: each term a coefficient times the
            // product of input columns (a column is x times a one-hot [I, 1] constant).
            let ni = e.sources.len();
            let mut total: Option<String> = None;
            for (t, (term, &coef)) in ph.terms.iter().zip(&ph.coef).enumerate() {
                let at = format!("{en}:physics{t}");
                let mut v = g.constant(&format!("{at}:coef"), &[1], &[coef]);
                for (j, &i) in term.iter().enumerate() {
                    let mut sel = vec![0.0; ni];
                    sel[i] = 1.0;
                    let s = g.constant(&format!("{at}:select{j}"), &[ni, 1], &sel);
                    let col = g.node("MatMul", &[&x, &s], &format!("{at}:column{j}"));
                    v = g.node("Mul", &[&v, &col], &format!("{at}:times{j}"));
                }
                total = Some(match total {
                    None => v,
                    Some(p) => g.node("Add", &[&p, &v], &format!("{at}:sum")),
                });
            }
            if let Some(total) = total {
                est = g.node("Add", &[&est, &total], &format!("{en}:greybox"));
            }
        }
        estimates.push(est);
    }
    // Outputs, each [N].
    for o in &plan.outputs {
        let name = &o.signal.name;
        match o.kind {
            OutputKind::Estimator(k) => {
                let e = estimates[k].clone();
                g.node("Squeeze", &[&e, "axis_1"], name);
            }
            OutputKind::Flag {
                input: a,
                threshold,
            } => {
                let abs = g.node("Abs", &[&input(a)], &format!("{name}:abs"));
                let t = g.constant(&format!("{name}:threshold"), &[], &[threshold]);
                let b = g.node("GreaterOrEqual", &[&abs, &t], &format!("{name}:bool"));
                g.node_attr("Cast", &[&b], name, Some(("to", i64::from(elem.code()))));
            }
        }
    }
    let signals: Vec<serde_json::Value> = plan
        .inputs
        .iter()
        .map(|s| ("input", s))
        .chain(plan.outputs.iter().map(|o| ("output", &o.signal)))
        .map(|(role, s)| {
            serde_json::json!({"name": s.name, "role": role, "unit": s.unit, "description": s.description})
        })
        .collect();
    let mut metadata = vec![
        entry("vestim:source", origin),
        entry(
            "vestim:signals",
            &serde_json::to_string(&signals).expect("JSON"),
        ),
    ];
    for s in plan
        .inputs
        .iter()
        .chain(plan.outputs.iter().map(|o| &o.signal))
    {
        metadata.push(entry(&format!("unit:{}", s.name), &s.unit));
    }
    let model = ModelProto {
        ir_version: Some(IR_VERSION),
        opset_import: vec![OperatorSetIdProto {
            domain: Some(String::new()),
            version: Some(OPSET),
        }],
        producer_name: Some("vestim".into()),
        producer_version: Some(env!("CARGO_PKG_VERSION").into()),
        domain: Some("vestim".into()),
        model_version: Some(1),
        doc_string: Some(format!("{} Exported from {origin}.", plan.description)),
        graph: Some(GraphProto {
            node: g.nodes,
            name: Some(plan.name.clone()),
            initializer: g.init,
            doc_string: Some(plan.description.clone()),
            input: plan
                .inputs
                .iter()
                .map(|s| value_info(s, elem))
                .chain((state_size > 0).then(|| {
                    state_info(
                        STATE_IN,
                        state_size,
                        elem,
                        "the state before this sample, one row per stream: all zeros before a stream's first sample, then the last call's state_next",
                    )
                }))
                .collect(),
            output: plan
                .outputs
                .iter()
                .map(|o| value_info(&o.signal, elem))
                .chain((state_size > 0).then(|| {
                    state_info(
                        STATE_OUT,
                        state_size,
                        elem,
                        "the state after this sample: feed it back as state with the stream's next sample (in time order, t increasing)",
                    )
                }))
                .collect(),
        }),
        metadata_props: metadata,
    };
    model.encode_to_vec()
}
