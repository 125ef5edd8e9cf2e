//! The C99 export: one header and one source file per precision, from a [`Plan`].
//!
//! No heap, no global state (the weights are `static const` arrays), nothing beyond
//! `<math.h>` and the freestanding `<stdint.h>`; one call per sample:
//!
//! ```c
//! vestim_inputs in = {0};
//! vestim_outputs out;
//! in.ax = 1.2; /* ... every input, SI units ... */
//! int status = vestim_estimate(&in, &out); /* 0, or 1 + the first non-finite input */
//! ```
//!
//! The code performs the operations of [`Plan::evaluate`] in the same order (clamp,
//! normalise, `b2 + sum w2 tanh(b1 + W1 u)`, denormalise, mean), so in `double` it equals
//! `vestim estimate` to rounding: the export's own `tanh` (below) and vestim's
//! ([`crate::nn::activation::tanh`]) are each within a few 1e-16 of the exact one, and vestim
//! fuses multiply-adds where the C (at `-std=c99`) rounds twice. The `float` copy does the same
//! in single precision. The `tanh` is written into the source (the text of `fn activation`, no
//! `<math.h>` call per hidden unit) and the hidden-unit loops run over consecutive values, so
//! that `-O3` vectorises them; at `-O2` gcc 12's cheap cost model leaves them scalar (99,000
//! instructions per sample in float at the paper's sizes, 237,000 with `<math.h>`'s `tanhf`;
//! BENCHMARKS.md, "Exported C estimator").
//!
//! Pure: returns text.

use super::plan::{FeatureExpr, OutputKind, Plan, Source};
use crate::engine::cpu::kernel;
use crate::nn::activation;

/// Arithmetic of a C export.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Precision {
    /// `double` (file and symbols `<name>`).
    F64,
    /// `float` (file and symbols `<name>_f32`).
    F32,
}

impl Precision {
    fn c_type(self) -> &'static str {
        match self {
            Precision::F64 => "double",
            Precision::F32 => "float",
        }
    }

    fn math(self, f: &str) -> String {
        match self {
            Precision::F64 => f.to_string(),
            Precision::F32 => format!("{f}f"),
        }
    }

    /// A literal that the compiler reads back as exactly this value (shortest round-trip
    /// digits, in exponent form so it is always a floating constant).
    pub fn literal(self, v: f64) -> String {
        match self {
            Precision::F64 => format!("{v:e}"),
            Precision::F32 => format!("{:e}f", v as f32),
        }
    }

    /// Bytes of one value.
    pub fn bytes(self) -> usize {
        match self {
            Precision::F64 => 8,
            Precision::F32 => 4,
        }
    }
}

/// A generated header and source.
#[derive(Debug, Clone, PartialEq)]
pub struct CCode {
    /// File name of the header (`vestim.h`).
    pub header_name: String,
    /// The header's text.
    pub header: String,
    /// File name of the source (`vestim.c`).
    pub source_name: String,
    /// The source's text.
    pub source: String,
    /// Bytes of the `static const` tables (weights and normalisation).
    pub table_bytes: usize,
}

/// The symbol prefix of a plan in a precision: `vestim` or `vestim_f32`.
pub fn prefix(plan: &Plan, p: Precision) -> String {
    match p {
        Precision::F64 => plan.name.clone(),
        Precision::F32 => format!("{}_f32", plan.name),
    }
}

fn comment(s: &str) -> String {
    s.replace("*/", "* /")
}

/// Words wrapped to about 90 columns, each line starting with `lead`.
fn wrap(text: &str, lead: &str) -> String {
    let mut out = String::new();
    let mut line = String::new();
    for w in text.split_whitespace() {
        if !line.is_empty() && line.len() + w.len() + 1 > 90 - lead.len() {
            out.push_str(lead);
            out.push_str(&line);
            out.push('\n');
            line.clear();
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(w);
    }
    if !line.is_empty() {
        out.push_str(lead);
        out.push_str(&line);
        out.push('\n');
    }
    out
}

/// A network's parameters in the order the C reads them: `W1` by input (`inputs` rows of
/// `hidden` values, so that the hidden-unit loops run over consecutive values), then `b1`,
/// `w2` and `b2` as in vestim's layout (`W1` by hidden unit).
fn c_params(inputs: usize, hidden: usize, params: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(params.len());
    for i in 0..inputs {
        out.extend((0..hidden).map(|h| params[h * inputs + i]));
    }
    out.extend_from_slice(&params[inputs * hidden..]);
    out
}

/// The C of `tanh` in precision `p`: no branch but the clamp, no table, no library call
/// (`fabs` and `copysign` compile to bit masks), so that a vectorising compiler can map the
/// hidden-unit loop onto SIMD lanes. `tanh|x| = E / (E + 2)` with `E = expm1(2|x|) = 2^y - 1`,
/// `y = 2 log2(e) |x| = n + u`, `n` the nearest integer (`|u| <= 1/2`, by the magic-number
/// rounding of [`crate::nn::activation::tanh`]), `E = 2^n (2^u - 1) + (2^n - 1)`: `2^u - 1 = u
/// q(u)` keeps the small arguments accurate (no `1 - 2 / (1 + e)` cancellation) and `2^n` is
/// written into the exponent field. `|x|` is clamped where `tanh` rounds to 1 (19.1 in
/// double, 9.1 in float). Double uses `nn::activation`'s degree-11 polynomial for `2^u`, float
/// the CPU engine's degree-6 one; absolute errors against the exact `tanh` are measured in
/// BENCHMARKS.md ("Exported C estimator").
fn activation(p: Precision) -> String {
    let poly32: Vec<f64> = kernel::EXP2_POLY_F32[1..]
        .iter()
        .map(|&c| f64::from(c))
        .collect();
    let (t, bits, clamp, magic, poly, bias, shift): (_, _, f64, f64, &[f64], u32, u32) = match p {
        Precision::F64 => (
            "double",
            "uint64_t",
            activation::TANH_CLAMP,
            activation::ROUND_MAGIC,
            &activation::EXP2_POLY[1..],
            1023,
            52,
        ),
        Precision::F32 => (
            "float",
            "uint32_t",
            f64::from(kernel::TANH_CLAMP_F32),
            f64::from(kernel::ROUND_MAGIC_F32),
            &poly32,
            127,
            23,
        ),
    };
    let lit = |v: f64| p.literal(v);
    let mut q = format!("    q = {};\n", lit(poly[poly.len() - 1]));
    for c in poly[..poly.len() - 1].iter().rev() {
        q.push_str(&format!("    q = q * u + {};\n", lit(*c)));
    }
    format!(
        "/* tanh(x) without library calls or tables and with no branch but the clamp, so that the\n\
         * hidden-unit loop vectorises: tanh|x| = E / (E + 2), E = expm1(2|x|) = 2^n (2^u - 1) +\n\
         * (2^n - 1) with 2 log2(e) |x| = n + u, n an integer, |u| <= 1/2. */\n\
         union bits_{t} {{\n    {t} value;\n    {bits} bits;\n}};\n\n\
         static inline {t} activation({t} x)\n{{\n    union bits_{t} k;\n\
         \x20   {t} ax = {fabs}(x), y, n, u, q, e;\n\
         \x20   ax = ax > {c} ? {c} : ax;\n    y = ax * {log2e2};\n\
         \x20   k.value = y + {m}; /* n in the low mantissa bits */\n    n = k.value - {m};\n    u = y - n;\n\
         {q}\x20   k.bits = (k.bits + {bias}u) << {shift}; /* 2^n */\n\
         \x20   e = k.value * (q * u) + (k.value - {one});\n\
         \x20   return {copysign}(e / (e + {two}), x);\n}}\n\n",
        fabs = p.math("fabs"),
        copysign = p.math("copysign"),
        c = lit(clamp),
        log2e2 = lit(2.0 * std::f64::consts::LOG2_E),
        m = lit(magic),
        one = lit(1.0),
        two = lit(2.0),
    )
}

/// The header and source of `plan` in precision `p`; `origin` (the model file) is named in
/// their first comment.
pub fn generate(plan: &Plan, p: Precision, origin: &str) -> CCode {
    let pre = prefix(plan, p);
    let upper = pre.to_ascii_uppercase();
    let t = p.c_type();
    let version = env!("CARGO_PKG_VERSION");
    let max_inputs = plan
        .estimators
        .iter()
        .map(|e| e.sources.len())
        .max()
        .unwrap_or(1);

    // The header.
    let mut h = String::new();
    h.push_str(&format!(
        "/* {pre}.h: generated by vestim {version} from {}; do not edit.\n *\n",
        comment(origin)
    ));
    h.push_str(&wrap(&comment(&plan.description), " * "));
    h.push_str(&format!(
        " *\n * Arithmetic: {t}. C99, no heap, no global state, only <math.h> and <stdint.h>;\n * link with -lm.\n\
         *\n * Use (one call per sample, units as in the field comments):\n\
         *\n *     {pre}_inputs in = {{0}};\n *     {pre}_outputs out;\n{}\
         *     in.{} = ...;  (every input)\n *     if ({pre}_estimate({}&in, &out) != 0) {{ ... {} ... }}\n */\n",
        if plan.is_dynamic() {
            format!(" *     {pre}_state st;\n *     {pre}_reset(&st);  (once, before the first sample)\n")
        } else {
            String::new()
        },
        plan.inputs[0].ident,
        if plan.is_dynamic() { "&st, " } else { "" },
        if plan.is_dynamic() {
            "a NaN or infinite input, or a time step refused"
        } else {
            "a NaN or infinite input"
        }
    ));
    h.push_str(&format!(
        "#ifndef {upper}_H\n#define {upper}_H\n\n#ifdef __cplusplus\nextern \"C\" {{\n#endif\n\n"
    ));
    h.push_str(&format!(
        "/** Number of inputs (fields of {pre}_inputs). */\n#define {upper}_NUM_INPUTS {}\n",
        plan.inputs.len()
    ));
    h.push_str(&format!(
        "/** Number of outputs (fields of {pre}_outputs). */\n#define {upper}_NUM_OUTPUTS {}\n\n",
        plan.outputs.len()
    ));
    h.push_str("/** One sample of the measured inputs. */\ntypedef struct {\n");
    for s in &plan.inputs {
        h.push_str(&format!(
            "    {t} {}; /**< {} [{}]: {} */\n",
            s.ident,
            comment(&s.name),
            comment(&s.unit),
            comment(&s.description)
        ));
    }
    h.push_str(&format!("}} {pre}_inputs;\n\n"));
    h.push_str("/** The estimates of one sample. */\ntypedef struct {\n");
    for o in &plan.outputs {
        let s = &o.signal;
        h.push_str(&format!(
            "    {t} {}; /**< {} [{}]: {} */\n",
            s.ident,
            comment(&s.name),
            comment(&s.unit),
            comment(&s.description)
        ));
    }
    h.push_str(&format!("}} {pre}_outputs;\n\n"));
    let state = plan.state_size();
    if state == 0 {
        h.push_str(&format!(
            "/**\n * Estimates every output of one sample from `in` into `out`. Reentrant: it reads\n\
             * only its arguments and constant tables.\n *\n\
             * Returns 0, or k + 1 when input k (in field order) is NaN or infinite; the outputs are\n\
             * then not meaningful.\n */\nint {pre}_estimate(const {pre}_inputs *in, {pre}_outputs *out);\n\n"
        ));
    } else {
        h.push_str(&format!(
            "/** Number of values of the state between samples. */\n#define {upper}_STATE_SIZE {state}\n\n\
             /**\n * The state between samples: the last sample's time, whether a sample was seen,\n\
             * then each low-pass filter's output and rate. All zeros ({pre}_reset) before the\n\
             * first sample; one state per stream of samples.\n */\n\
             typedef struct {{\n    {t} s[{upper}_STATE_SIZE];\n}} {pre}_state;\n\n\
             /** Sets `st` to the state before the first sample. */\nvoid {pre}_reset({pre}_state *st);\n\n\
             /**\n * Estimates every output of one sample from `in` into `out` and advances `st`\n\
             * past it. Reentrant: it reads only its arguments and constant tables. Some inputs\n\
             * pass through low-pass filters stepped on the input `t`: call it once per sample,\n\
             * in time order.\n *\n\
             * Returns 0; k + 1 when input k (in field order) is NaN or infinite (the outputs are\n\
             * then not meaningful and `st` is left as it was); or -1 when `t` does not increase\n\
             * or steps further than a filter takes (`st` and `out` are left as they were).\n */\n\
             int {pre}_estimate({pre}_state *st, const {pre}_inputs *in, {pre}_outputs *out);\n\n"
        ));
    }
    h.push_str(&format!(
        "#ifdef __cplusplus\n}}\n#endif\n\n#endif /* {upper}_H */\n"
    ));

    // The source.
    let lit = |v: f64| p.literal(v);
    let mut c = String::new();
    c.push_str(&format!(
        "/* {pre}.c: generated by vestim {version} from {}; do not edit. See {pre}.h. */\n\n",
        comment(origin)
    ));
    c.push_str(&format!(
        "#include \"{pre}.h\"\n\n#include <math.h>\n#include <stdint.h>\n\n"
    ));
    c.push_str(&format!(
        "/* One network: y = b2 + sum_h w2[h] tanh(b1[h] + sum_i W1[i][h] u[i]) on normalised\n\
         * inputs u = (clamp(x, lo, hi) - lo) * gain + offset, denormalised as\n\
         * (y + out_offset) / out_gain + out_lo; a cascade adds sum_i wl[i] v[i] with the\n\
         * unclamped v = (x - lo) * gain + offset. */\n\
         struct net {{\n    int inputs;\n    int hidden;\n    int normalised;\n    int clamped;\n\
         \x20   int cascade; /* direct input-to-output weights wl after b2 */\n\
         \x20   const {t} *params; /* W1 (inputs rows of hidden values), b1, w2, b2[, wl] */\n\
         \x20   const {t} *in_map; /* per input: lo, hi, gain, offset */\n\
         \x20   {t} out_lo;\n    {t} out_gain;\n    {t} out_offset;\n}};\n\n"
    ));
    let mut table_values = 0usize;
    for (k, e) in plan.estimators.iter().enumerate() {
        for (m, n) in e.nets.iter().enumerate() {
            c.push_str(&format!(
                "/* {}, network {} of {}: {}-{}-1 */\nstatic const {t} net{k}_{m}_params[{}] = {{\n",
                comment(&e.name),
                m + 1,
                e.nets.len(),
                n.layout.inputs,
                n.layout.hidden,
                n.params.len()
            ));
            for chunk in c_params(n.layout.inputs, n.layout.hidden, &n.params).chunks(4) {
                let vals: Vec<String> = chunk.iter().map(|&v| lit(v)).collect();
                c.push_str(&format!("    {},\n", vals.join(", ")));
            }
            c.push_str("};\n");
            table_values += n.params.len();
            if n.norm.is_some() {
                c.push_str(&format!(
                    "static const {t} net{k}_{m}_in_map[{}] = {{\n",
                    4 * n.layout.inputs
                ));
                for i in 0..n.layout.inputs {
                    let r = n.input_map(i).expect("normalised");
                    c.push_str(&format!(
                        "    {}, {}, {}, {}, /* {} */\n",
                        lit(r[0]),
                        lit(r[1]),
                        lit(r[2]),
                        lit(r[3]),
                        comment(&e.source_names[i])
                    ));
                }
                c.push_str("};\n");
                table_values += 4 * n.layout.inputs + 3;
            }
        }
        if e.nets.is_empty() {
            // The physical structure alone: no network table.
            continue;
        }
        c.push_str(&format!(
            "static const struct net est{k}_nets[{}] = {{\n",
            e.nets.len()
        ));
        for (m, n) in e.nets.iter().enumerate() {
            let (norm, map, out) = match n.output_map() {
                Some(o) => (1, format!("net{k}_{m}_in_map"), o),
                None => (0, "0".to_string(), [0.0, 1.0, 0.0]),
            };
            c.push_str(&format!(
                "    {{{}, {}, {norm}, {}, {}, net{k}_{m}_params, {map}, {}, {}, {}}},\n",
                n.layout.inputs,
                n.layout.hidden,
                i32::from(e.clamp && norm == 1),
                i32::from(n.layout.skips() > 0),
                lit(out[0]),
                lit(out[1]),
                lit(out[2])
            ));
        }
        c.push_str("};\n\n");
    }
    // In float the output sum is compensated (Kahan): the slip networks' outputs are small
    // differences of large terms, and a plain float sum lost up to 1.5e-5 of their peak on
    // the double lane change, the compensated one 0.9e-5 (do not build with -ffast-math,
    // which may remove the compensation).
    let (comp_decl, accumulate) = match p {
        Precision::F64 => (String::new(), "        y += w2[h] * a[h];\n".to_string()),
        Precision::F32 => (
            format!("    {t} lost = {};\n", lit(0.0)),
            format!(
                "        {{\n            {t} term = w2[h] * a[h] - lost;\n            {t} sum = y + term;\n            lost = (sum - y) - term;\n            y = sum;\n        }}\n"
            ),
        ),
    };
    let max_hidden = plan
        .estimators
        .iter()
        .flat_map(|e| e.nets.iter().map(|n| n.layout.hidden))
        .max()
        .unwrap_or(1);
    c.push_str(&activation(p));
    c.push_str(&format!(
        "#define MAX_INPUTS {max_inputs}\n#define MAX_HIDDEN {max_hidden}\n\n"
    ));
    // One evaluation function per input count, the sum over the inputs written out: a loop
    // over a count read from the struct costs several instructions per multiply-add.
    let mut counts: Vec<usize> = plan
        .estimators
        .iter()
        .filter(|e| !e.nets.is_empty())
        .map(|e| e.sources.len())
        .collect();
    counts.sort_unstable();
    counts.dedup();
    for &ni in &counts {
        let mut pre_act = "b1[h]".to_string();
        for i in 0..ni {
            let col = if i == 0 {
                "w1[h]".to_string()
            } else {
                format!("w1[{i} * n->hidden + h]")
            };
            pre_act.push_str(&format!("\n                + {col} * u[{i}]"));
        }
        c.push_str(&format!(
            "/* One network of {ni} inputs. */\n\
             static {t} net_eval_{ni}(const struct net *n, const {t} *x)\n{{\n\
             \x20   {t} u[{ni}];\n    {t} v[{ni}]; /* u unclamped, for a cascade's direct terms */\n\
             \x20   {t} a[MAX_HIDDEN]; /* pre-activations, then activations */\n\
             \x20   const {t} *w1 = n->params;\n\
             \x20   const {t} *b1 = w1 + n->hidden * {ni};\n    const {t} *w2 = b1 + n->hidden;\n\
             \x20   {t} y = w2[n->hidden];\n{comp_decl}    int i, h;\n\
             \x20   for (i = 0; i < {ni}; ++i) {{\n        {t} c = x[i];\n        v[i] = x[i];\n\
             \x20       if (n->normalised) {{\n            const {t} *r = n->in_map + 4 * i;\n\
             \x20           if (n->clamped) {{\n                c = c < r[0] ? r[0] : (c > r[1] ? r[1] : c);\n            }}\n\
             \x20           c = (c - r[0]) * r[2] + r[3];\n            v[i] = (x[i] - r[0]) * r[2] + r[3];\n        }}\n        u[i] = c;\n    }}\n\
             \x20   if (n->cascade) {{\n        const {t} *wl = w2 + n->hidden + 1;\n\
             \x20       for (i = 0; i < {ni}; ++i) {{\n            y += wl[i] * v[i];\n        }}\n    }}\n\
             \x20   /* Loops over the hidden units, each over consecutive values (W1 is stored by\n\
             \x20    * input), for the compiler to vectorise. */\n\
             \x20   for (h = 0; h < n->hidden; ++h) {{\n        a[h] = {pre_act};\n    }}\n\
             \x20   for (h = 0; h < n->hidden; ++h) {{\n        a[h] = activation(a[h]);\n    }}\n\
             \x20   for (h = 0; h < n->hidden; ++h) {{\n{accumulate}    }}\n\
             \x20   return n->normalised ? (y + n->out_offset) / n->out_gain + n->out_lo : y;\n}}\n\n\
             /* The mean of an ensemble's outputs ({ni} inputs). */\n\
             static {t} ensemble_{ni}(const struct net *nets, int count, const {t} *x)\n{{\n\
             \x20   {t} sum = {};\n    int k;\n    for (k = 0; k < count; ++k) {{\n        sum += net_eval_{ni}(nets + k, x);\n    }}\n\
             \x20   return sum / ({t})count;\n}}\n\n",
            lit(0.0)
        ));
    }
    if state > 0 {
        c.push_str(&format!(
            "void {pre}_reset({pre}_state *st)\n{{\n    int i;\n    for (i = 0; i < {upper}_STATE_SIZE; ++i) {{\n        st->s[i] = {};\n    }}\n}}\n\n",
            lit(0.0)
        ));
        c.push_str(&format!(
            "int {pre}_estimate({pre}_state *st, const {pre}_inputs *in, {pre}_outputs *out)\n{{\n\
             \x20   {t} f[{}]; /* features */\n    {t} e[{}]; /* estimates, in run order */\n\
             \x20   {t} x[MAX_INPUTS];\n    {t} next[{upper}_STATE_SIZE]; /* the state after this sample */\n\
             \x20   {t} dt = in->{} - st->s[0];\n    int started = st->s[1] != {};\n    int status = 0;\n    int i;\n\
             \x20   for (i = 0; i < {upper}_STATE_SIZE; ++i) {{\n        next[i] = st->s[i];\n    }}\n",
            plan.features.len(),
            plan.estimators.len(),
            plan.inputs[plan.time_input().expect("a dynamic plan has a time input")].ident,
            lit(0.0)
        ));
    } else {
        c.push_str(&format!(
            "int {pre}_estimate(const {pre}_inputs *in, {pre}_outputs *out)\n{{\n\
             \x20   {t} f[{}]; /* features */\n    {t} e[{}]; /* estimates, in run order */\n\
             \x20   {t} x[MAX_INPUTS];\n    int status = 0;\n",
            plan.features.len(),
            plan.estimators.len()
        ));
    }
    for (k, s) in plan.inputs.iter().enumerate() {
        c.push_str(&format!(
            "    if (status == 0 && !isfinite(in->{})) {{\n        status = {};\n    }}\n",
            s.ident,
            k + 1
        ));
    }
    let input = |a: usize| format!("in->{}", plan.inputs[a].ident);
    let mut lp = 0;
    for (k, f) in plan.features.iter().enumerate() {
        if let FeatureExpr::LowPass {
            input: a, filter, ..
        } = *f
        {
            // The step of vestim::data::features::LowPass, term by term.
            let (y, v) = (2 + 2 * lp, 3 + 2 * lp);
            lp += 1;
            let (k1, k2) = filter.gains();
            c.push_str(&format!(
                "    /* {}: low-pass, natural frequency {} rad/s, damping {} */\n\
                 \x20   if (started) {{\n        if (status == 0 && !(dt > {} && dt <= {})) {{\n            return -1;\n        }}\n\
                 \x20       next[{v}] += dt * ({} * ({} - next[{y}]) - {} * next[{v}]);\n\
                 \x20       next[{y}] += dt * next[{v}];\n    }} else {{\n\
                 \x20       next[{y}] = {};\n        next[{v}] = {};\n    }}\n    f[{k}] = next[{y}];\n",
                comment(&plan.inputs[a].name),
                filter.wn,
                filter.zeta,
                lit(0.0),
                lit(filter.max_step()),
                lit(k1),
                input(a),
                lit(k2),
                input(a),
                lit(0.0)
            ));
            continue;
        }
        let expr = match *f {
            FeatureExpr::LowPass { .. } => unreachable!("written above"),
            FeatureExpr::Input(a) => input(a),
            FeatureExpr::Difference(a, b) => format!("{} - {}", input(a), input(b)),
            FeatureExpr::Ratio {
                numerator,
                denominator,
                floor,
            } => format!(
                "{} / {}({}({}), {})",
                input(numerator),
                p.math("fmax"),
                p.math("fabs"),
                input(denominator),
                lit(floor)
            ),
        };
        c.push_str(&format!("    f[{k}] = {expr};\n"));
    }
    for (k, e) in plan.estimators.iter().enumerate() {
        c.push_str(&format!(
            "    /* {} from {} */\n",
            comment(&e.name),
            comment(&e.source_names.join(", "))
        ));
        for (i, s) in e.sources.iter().enumerate() {
            let v = match *s {
                Source::Feature(j) => format!("f[{j}]"),
                Source::Estimator(j) => format!("e[{j}]"),
            };
            c.push_str(&format!("    x[{i}] = {v};\n"));
        }
        if e.nets.is_empty() {
            c.push_str(&format!("    e[{k}] = {};\n", lit(0.0)));
        } else {
            c.push_str(&format!(
                "    e[{k}] = ensemble_{}(est{k}_nets, {}, x);\n",
                e.sources.len(),
                e.nets.len()
            ));
        }
        if let Some(ph) = &e.physics {
            // The grey-box structure on the raw inputs, written out term by term.
            c.push_str(&format!("    /* {} */\n", comment(&ph.describe)));
            for (term, &coef) in ph.terms.iter().zip(&ph.coef) {
                let mut v = lit(coef);
                for i in term {
                    v.push_str(&format!(" * x[{i}]"));
                }
                c.push_str(&format!("    e[{k}] += {v};\n"));
            }
        }
    }
    for o in &plan.outputs {
        let v = match o.kind {
            OutputKind::Estimator(k) => format!("e[{k}]"),
            OutputKind::Flag {
                input: a,
                threshold,
            } => format!(
                "{}({}) >= {} ? {} : {}",
                p.math("fabs"),
                input(a),
                lit(threshold),
                lit(1.0),
                lit(0.0)
            ),
        };
        c.push_str(&format!("    out->{} = {v};\n", o.signal.ident));
    }
    if state > 0 {
        c.push_str(&format!(
            "    if (status == 0) {{\n        next[0] = in->{};\n        next[1] = {};\n\
             \x20       for (i = 0; i < {upper}_STATE_SIZE; ++i) {{\n            st->s[i] = next[i];\n        }}\n    }}\n",
            plan.inputs[plan.time_input().expect("a dynamic plan has a time input")].ident,
            lit(1.0)
        ));
    }
    c.push_str("    return status;\n}\n");
    CCode {
        header_name: format!("{pre}.h"),
        header: h,
        source_name: format!("{pre}.c"),
        source: c,
        table_bytes: table_values * p.bytes(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn literals_read_back_exactly() {
        for v in [0.1, -9.1, 1e-300, 123456.789, 2.0 / 3.0, 0.0, -1.0] {
            let s = Precision::F64.literal(v);
            assert_eq!(s.parse::<f64>().unwrap(), v, "{s}");
            let s = Precision::F32.literal(v);
            assert_eq!(
                s.trim_end_matches('f').parse::<f32>().unwrap(),
                v as f32,
                "{s}"
            );
            assert!(s.contains('e') && s.ends_with('f'));
        }
    }
}
