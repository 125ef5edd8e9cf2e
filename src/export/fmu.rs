//! The FMU export: an FMI 2.0 co-simulation FMU of a [`Plan`], with its C sources and a Linux
//! x86-64 binary built by the system's C compiler at export time.
//!
//! The archive holds `modelDescription.xml` (every input and output with its unit, the units
//! declared with their SI base units where vestim knows them, and the model structure: which
//! inputs each output depends on), `sources/` (the `double` C export and `fmu.c`, the FMI
//! 2.0 functions around it) and `binaries/linux64/<name>.so`. The outputs have direct
//! feed-through: they are computed from the inputs last set, whenever they are read (a
//! co-simulation master that reads them after `fmi2DoStep(t, h)` gets the estimate of the
//! inputs it set at `t`). A dynamic estimator (low-pass filters on the input `t`,
//! [`super::plan::Plan::is_dynamic`]) computes them from the state after the last step, and
//! `fmi2DoStep` keeps the state they lead to: one step per sample, `t` increasing.
//! `fmi2DoStep` returns `fmi2Warning` (and logs the input) when an input is NaN or infinite,
//! or when a time step is refused (the state is then kept).
//!
//! [`model_description`] and [`wrapper_source`] are pure; [`build_binary`] runs the compiler.

use super::c::CCode;
use super::plan::Plan;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The FMI platform folder of the binary, and its file extension.
pub const PLATFORM: &str = "linux64";

/// An FMU that cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    /// Not a Linux x86-64 host.
    #[error("the FMU export builds a Linux x86-64 (linux64) binary with the system's C compiler; this host is {0}. Export the C sources (--format c) and build the FMU's binary there")]
    Platform(String),
    /// No compiler.
    #[error("the FMU export needs a C compiler to build its binary, and `{compiler}` cannot be run: {source}. Install one (e.g. `apt-get install gcc`) or name it in CC")]
    NoCompiler {
        /// The command tried.
        compiler: String,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// The compiler failed.
    #[error("`{command}` failed:\n{stderr}")]
    Compile {
        /// The command line.
        command: String,
        /// What the compiler printed.
        stderr: String,
    },
    /// The scratch folder or the archive could not be written.
    #[error("building the FMU in {path}: {source}")]
    Io {
        /// Where.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// The archive could not be written.
    #[error("writing the FMU archive: {0}")]
    Zip(#[from] zip::result::ZipError),
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

fn c_string(s: &str) -> String {
    let mut out = String::from("\"");
    for ch in s.chars() {
        match ch {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_ascii() && !c.is_ascii_control() => out.push(c),
            _ => out.push('?'),
        }
    }
    out.push('"');
    out
}

/// SI base-unit exponents `(kg, m, s, rad)` of the units vestim's channels use.
fn base_unit(unit: &str) -> Option<[i32; 4]> {
    Some(match unit {
        "-" | "1" => [0, 0, 0, 0],
        "m" => [0, 1, 0, 0],
        "s" => [0, 0, 1, 0],
        "m/s" => [0, 1, -1, 0],
        "m/s^2" => [0, 1, -2, 0],
        "rad" => [0, 0, 0, 1],
        "rad/s" => [0, 0, -1, 1],
        "rad/s^2" => [0, 0, -2, 1],
        "N" => [1, 1, -2, 0],
        "N m" | "N*m" | "Nm" => [1, 2, -2, 0],
        "kg" => [1, 0, 0, 0],
        _ => return None,
    })
}

/// A GUID for the FMU from the bytes of its sources (the same sources, the same GUID).
pub fn guid(seed: &[u8]) -> String {
    let hash = |offset: u64| {
        let mut h = offset;
        for &b in seed {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        h
    };
    let (a, b) = (hash(0xcbf2_9ce4_8422_2325), hash(0x6c62_272e_07bb_0142));
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}

/// `modelDescription.xml`.
pub fn model_description(plan: &Plan, guid: &str, sources: &[&str]) -> String {
    let name = &plan.name;
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    x.push_str(&format!(
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"{}\" guid=\"{guid}\" description=\"{}\" \
         generationTool=\"vestim {}\" variableNamingConvention=\"flat\" numberOfEventIndicators=\"0\">\n",
        xml(name),
        xml(&plan.description),
        env!("CARGO_PKG_VERSION")
    ));
    x.push_str(&format!(
        "  <CoSimulation modelIdentifier=\"{name}\" canHandleVariableCommunicationStepSize=\"true\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"false\">\n    <SourceFiles>\n"
    ));
    for s in sources {
        x.push_str(&format!("      <File name=\"{}\"/>\n", xml(s)));
    }
    x.push_str("    </SourceFiles>\n  </CoSimulation>\n");
    let signals: Vec<_> = plan
        .inputs
        .iter()
        .chain(plan.outputs.iter().map(|o| &o.signal))
        .collect();
    let mut units: Vec<&str> = Vec::new();
    for s in &signals {
        if !s.unit.is_empty() && !units.contains(&s.unit.as_str()) {
            units.push(&s.unit);
        }
    }
    if !units.is_empty() {
        x.push_str("  <UnitDefinitions>\n");
        for u in &units {
            match base_unit(u) {
                Some(e) => {
                    let attrs: String = ["kg", "m", "s", "rad"]
                        .iter()
                        .zip(e)
                        .filter(|(_, v)| *v != 0)
                        .map(|(n, v)| format!(" {n}=\"{v}\""))
                        .collect();
                    x.push_str(&format!(
                        "    <Unit name=\"{}\">\n      <BaseUnit{attrs}/>\n    </Unit>\n",
                        xml(u)
                    ));
                }
                None => x.push_str(&format!("    <Unit name=\"{}\"/>\n", xml(u))),
            }
        }
        x.push_str("  </UnitDefinitions>\n");
    }
    x.push_str("  <LogCategories>\n    <Category name=\"logStatusWarning\"/>\n    <Category name=\"logStatusError\"/>\n  </LogCategories>\n");
    x.push_str("  <ModelVariables>\n");
    let unit_attr = |u: &str| {
        if u.is_empty() {
            String::new()
        } else {
            format!(" unit=\"{}\"", xml(u))
        }
    };
    for (vr, s) in plan.inputs.iter().enumerate() {
        x.push_str(&format!(
            "    <!-- index {} -->\n    <ScalarVariable name=\"{}\" valueReference=\"{vr}\" description=\"{}\" causality=\"input\" variability=\"continuous\">\n      <Real{} start=\"0\"/>\n    </ScalarVariable>\n",
            vr + 1,
            xml(&s.name),
            xml(&s.description),
            unit_attr(&s.unit)
        ));
    }
    let ni = plan.inputs.len();
    for (k, o) in plan.outputs.iter().enumerate() {
        let s = &o.signal;
        x.push_str(&format!(
            "    <!-- index {} -->\n    <ScalarVariable name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"output\" variability=\"continuous\" initial=\"calculated\">\n      <Real{}/>\n    </ScalarVariable>\n",
            ni + k + 1,
            xml(&s.name),
            ni + k,
            xml(&s.description),
            unit_attr(&s.unit)
        ));
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    for section in ["Outputs", "InitialUnknowns"] {
        x.push_str(&format!("    <{section}>\n"));
        for k in 0..plan.outputs.len() {
            let deps: Vec<String> = plan
                .dependencies(k)
                .iter()
                .map(|i| (i + 1).to_string())
                .collect();
            let kinds = vec!["dependent"; deps.len()].join(" ");
            x.push_str(&format!(
                "      <Unknown index=\"{}\" dependencies=\"{}\" dependenciesKind=\"{kinds}\"/>\n",
                ni + k + 1,
                deps.join(" ")
            ));
        }
        x.push_str(&format!("    </{section}>\n"));
    }
    x.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    x
}

/// `fmu.c`: the FMI 2.0 co-simulation functions around the `double` C export `c`.
pub fn wrapper_source(plan: &Plan, c: &CCode, guid: &str) -> String {
    let pre = &plan.name;
    let ni = plan.inputs.len();
    let no = plan.outputs.len();
    let mut s = String::new();
    s.push_str(&format!(
        "/* fmu.c: the FMI 2.0 co-simulation interface of {pre}.c; generated by vestim {}; do not\n\
         * edit. Value references: inputs 0..{}, outputs {ni}..{} (modelDescription.xml). */\n\n",
        env!("CARGO_PKG_VERSION"),
        ni - 1,
        ni + no - 1
    ));
    s.push_str(&format!(
        "#include \"{}\"\n\n#include <stddef.h>\n#include <string.h>\n\n",
        c.header_name
    ));
    s.push_str(FMI2_DECLARATIONS);
    s.push_str(&format!("\n#define GUID {}\n\n", c_string(guid)));
    s.push_str(&format!(
        "static const char *const input_names[{ni}] = {{\n{}}};\n\n",
        plan.inputs
            .iter()
            .map(|i| format!("    {},\n", c_string(&i.name)))
            .collect::<String>()
    ));
    s.push_str(&format!(
        "typedef struct {{\n    fmi2CallbackLogger logger;\n    fmi2CallbackFreeMemory free_memory;\n\
         \x20   fmi2ComponentEnvironment environment;\n    char *name;\n    int logging;\n\
         \x20   {pre}_inputs in;\n    {pre}_outputs out;\n    int dirty;\n    int status;\n    fmi2Real time;\n{}}} instance;\n\n",
        if plan.is_dynamic() {
            format!("    {pre}_state state; /* after the last step */\n    {pre}_state next; /* after the inputs set now */\n")
        } else {
            String::new()
        }
    ));
    // Value reference -> field.
    s.push_str(
        "static fmi2Real *input_ref(instance *m, fmi2ValueReference vr)\n{\n    switch (vr) {\n",
    );
    for (k, i) in plan.inputs.iter().enumerate() {
        s.push_str(&format!("    case {k}: return &m->in.{};\n", i.ident));
    }
    s.push_str("    default: return NULL;\n    }\n}\n\n");
    s.push_str("static const fmi2Real *output_ref(const instance *m, fmi2ValueReference vr)\n{\n    switch (vr) {\n");
    for (k, o) in plan.outputs.iter().enumerate() {
        s.push_str(&format!(
            "    case {}: return &m->out.{};\n",
            ni + k,
            o.signal.ident
        ));
    }
    s.push_str("    default: return NULL;\n    }\n}\n\n");
    s.push_str(&format!(
        "#define DYNAMIC {}\n\n",
        u8::from(plan.is_dynamic())
    ));
    s.push_str(&WRAPPER_BODY.replace("PREFIX", pre));
    s
}

/// The FMI 2.0 types and function signatures (FMI 2.0 standard, sections 2.1.2 and 2.1.3),
/// declared here so that the sources compile on their own.
const FMI2_DECLARATIONS: &str = r#"/* FMI 2.0 platform types and callback functions (FMI 2.0 standard, 2.1.2-2.1.3). */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum {
    fmi2DoStepStatus,
    fmi2PendingStatus,
    fmi2LastSuccessfulTime,
    fmi2Terminated
} fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);

typedef struct {
    const fmi2CallbackLogger logger;
    const fmi2CallbackAllocateMemory allocateMemory;
    const fmi2CallbackFreeMemory freeMemory;
    const fmi2StepFinished stepFinished;
    const fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;
"#;

/// The FMI functions; `PREFIX` is the C export's prefix.
const WRAPPER_BODY: &str = r#"static void say(const instance *m, fmi2Status status, const char *category, const char *message,
                const char *detail)
{
    if (m != NULL && m->logger != NULL) {
        m->logger(m->environment, m->name, status, category, "%s%s", message, detail);
    }
}

/* The outputs of the inputs set now. A dynamic estimator (low-pass filters on the input t)
 * computes them from the state after the last step, and fmi2DoStep keeps the state they
 * lead to. */
static void update(instance *m)
{
    if (m->dirty) {
#if DYNAMIC
        m->next = m->state;
        m->status = PREFIX_estimate(&m->next, &m->in, &m->out);
#else
        m->status = PREFIX_estimate(&m->in, &m->out);
#endif
        m->dirty = 0;
    }
}

static void reset_state(instance *m)
{
#if DYNAMIC
    PREFIX_reset(&m->state);
    m->next = m->state;
#else
    (void)m;
#endif
}

static fmi2Status refuse(fmi2Component c, const char *what)
{
    say((const instance *)c, fmi2Error, "logStatusError", what, "");
    return fmi2Error;
}

const char *fmi2GetTypesPlatform(void)
{
    return "default";
}

const char *fmi2GetVersion(void)
{
    return "2.0";
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    (void)nCategories;
    (void)categories;
    ((instance *)c)->logging = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    instance *m;
    size_t n;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        return NULL;
    }
    if (instanceName == NULL) {
        instanceName = "";
    }
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, GUID) != 0) {
        if (functions->logger != NULL) {
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError", "%s",
                              fmuType != fmi2CoSimulation
                                  ? "this FMU supports co-simulation only"
                                  : "the GUID does not match modelDescription.xml");
        }
        return NULL;
    }
    m = (instance *)functions->allocateMemory(1, sizeof(instance));
    if (m == NULL) {
        return NULL;
    }
    n = strlen(instanceName) + 1;
    m->name = (char *)functions->allocateMemory(n, 1);
    if (m->name == NULL) {
        functions->freeMemory(m);
        return NULL;
    }
    memcpy(m->name, instanceName, n);
    m->logger = functions->logger;
    m->free_memory = functions->freeMemory;
    m->environment = functions->componentEnvironment;
    m->logging = loggingOn;
    memset(&m->in, 0, sizeof m->in);
    reset_state(m);
    m->dirty = 1;
    m->time = 0.0;
    update(m);
    return m;
}

void fmi2FreeInstance(fmi2Component c)
{
    instance *m = (instance *)c;
    if (m != NULL) {
        fmi2CallbackFreeMemory release = m->free_memory;
        release(m->name);
        release(m);
    }
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    ((instance *)c)->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    (void)c;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    update((instance *)c);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    (void)c;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    instance *m = (instance *)c;
    memset(&m->in, 0, sizeof m->in);
    reset_state(m);
    m->dirty = 1;
    m->time = 0.0;
    update(m);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    instance *m = (instance *)c;
    size_t k;
    update(m);
    for (k = 0; k < nvr; ++k) {
        const fmi2Real *in = input_ref(m, vr[k]);
        const fmi2Real *out = output_ref(m, vr[k]);
        if (in != NULL) {
            value[k] = *in;
        } else if (out != NULL) {
            value[k] = *out;
        } else {
            return refuse(c, "fmi2GetReal: unknown value reference");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    instance *m = (instance *)c;
    size_t k;
    for (k = 0; k < nvr; ++k) {
        fmi2Real *in = input_ref(m, vr[k]);
        if (in == NULL) {
            return refuse(c, "fmi2SetReal: only inputs can be set");
        }
        *in = value[k];
    }
    m->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse(c, "fmi2GetInteger: the FMU has no Integer variables");
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse(c, "fmi2GetBoolean: the FMU has no Boolean variables");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse(c, "fmi2GetString: the FMU has no String variables");
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse(c, "fmi2SetInteger: the FMU has no Integer variables");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse(c, "fmi2SetBoolean: the FMU has no Boolean variables");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse(c, "fmi2SetString: the FMU has no String variables");
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)state;
    return refuse(c, "fmi2GetFMUstate is not supported (canGetAndSetFMUstate is false)");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    (void)state;
    return refuse(c, "fmi2SetFMUstate is not supported (canGetAndSetFMUstate is false)");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    (void)state;
    return refuse(c, "fmi2FreeFMUstate is not supported (canGetAndSetFMUstate is false)");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    (void)state;
    (void)size;
    return refuse(c, "fmi2SerializedFMUstateSize is not supported");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size)
{
    (void)state;
    (void)bytes;
    (void)size;
    return refuse(c, "fmi2SerializeFMUstate is not supported");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state)
{
    (void)bytes;
    (void)size;
    (void)state;
    return refuse(c, "fmi2DeSerializeFMUstate is not supported");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    (void)vUnknown;
    (void)nUnknown;
    (void)vKnown;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return refuse(c, "fmi2GetDirectionalDerivative is not supported");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return refuse(c, "fmi2SetRealInputDerivatives is not supported (canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return refuse(c, "fmi2GetRealOutputDerivatives is not supported (maxOutputDerivativeOrder is 0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    instance *m = (instance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    update(m);
    m->time = currentCommunicationPoint + communicationStepSize;
    if (m->status < 0) {
        say(m, fmi2Warning, "logStatusWarning",
            "time step refused (the input t must increase, by at most what the low-pass filters take); the state is kept", "");
        return fmi2Warning;
    }
    if (m->status != 0) {
        say(m, fmi2Warning, "logStatusWarning", "NaN or infinite input: ",
            input_names[m->status - 1]);
        return fmi2Warning;
    }
#if DYNAMIC
    m->state = m->next;
#endif
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return refuse(c, "fmi2CancelStep: fmi2DoStep never returns fmi2Pending");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return refuse(c, "fmi2GetStatus: fmi2DoStep never returns fmi2Pending");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    if (s == fmi2LastSuccessfulTime) {
        *value = ((instance *)c)->time;
        return fmi2OK;
    }
    return refuse(c, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is available");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return refuse(c, "fmi2GetIntegerStatus: no such status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    if (s == fmi2Terminated) {
        *value = 0;
        return fmi2OK;
    }
    return refuse(c, "fmi2GetBooleanStatus: only fmi2Terminated is available");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return refuse(c, "fmi2GetStringStatus: no such status");
}
"#;

static BUILDS: AtomicUsize = AtomicUsize::new(0);

/// Compiles `sources` (name, text) into the FMU's shared library with the system's C
/// compiler (`CC`, else `cc`) in a scratch folder, and returns the library's bytes.
pub fn build_binary(name: &str, sources: &[(String, String)]) -> Result<Vec<u8>, FmuError> {
    if !(cfg!(target_os = "linux") && cfg!(target_arch = "x86_64")) {
        return Err(FmuError::Platform(format!(
            "{} {}",
            std::env::consts::OS,
            std::env::consts::ARCH
        )));
    }
    let dir = std::env::temp_dir().join(format!(
        "vestim-fmu-{}-{}",
        std::process::id(),
        BUILDS.fetch_add(1, Ordering::Relaxed)
    ));
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| FmuError::Io { path, source }
    };
    let result = (|| {
        std::fs::create_dir_all(&dir).map_err(io(&dir))?;
        for (file, text) in sources {
            let p = dir.join(file);
            let mut f = std::fs::File::create(&p).map_err(io(&p))?;
            f.write_all(text.as_bytes()).map_err(io(&p))?;
        }
        let compiler = std::env::var("CC")
            .ok()
            .filter(|c| !c.is_empty())
            .unwrap_or_else(|| "cc".into());
        let lib = format!("{name}.so");
        let mut args: Vec<String> = [
            "-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-o", &lib,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        args.extend(
            sources
                .iter()
                .filter(|(f, _)| f.ends_with(".c"))
                .map(|(f, _)| f.clone()),
        );
        args.push("-lm".into());
        let out = Command::new(&compiler)
            .args(&args)
            .current_dir(&dir)
            .output()
            .map_err(|source| FmuError::NoCompiler {
                compiler: compiler.clone(),
                source,
            })?;
        if !out.status.success() {
            return Err(FmuError::Compile {
                command: format!("{compiler} {}", args.join(" ")),
                stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
            });
        }
        let p = dir.join(&lib);
        std::fs::read(&p).map_err(io(&p))
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}

/// The FMU archive: `files` as (path inside the archive, bytes), deflated, with fixed
/// timestamps so that the same export gives the same bytes.
pub fn archive(files: &[(String, Vec<u8>)]) -> Result<Vec<u8>, FmuError> {
    use zip::write::SimpleFileOptions;
    let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    for (path, bytes) in files {
        let mode = if path.ends_with(".so") { 0o755 } else { 0o644 };
        let opts = SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default())
            .unix_permissions(mode);
        w.start_file(path.as_str(), opts)?;
        w.write_all(bytes).map_err(|source| FmuError::Io {
            path: PathBuf::from(path),
            source,
        })?;
    }
    Ok(w.finish()?.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guids_are_stable_and_differ_by_content() {
        let a = guid(b"abc");
        assert_eq!(a, guid(b"abc"));
        assert_ne!(a, guid(b"abd"));
        assert_eq!(a.len(), 38);
        assert!(a.starts_with('{') && a.ends_with('}'));
    }

    #[test]
    fn xml_text_is_escaped() {
        assert_eq!(xml("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
        assert_eq!(base_unit("N"), Some([1, 1, -2, 0]));
        assert_eq!(base_unit("furlong"), None);
    }
}
