//! `vestim export`: the virtual sensors outside vestim, as C99 source, an ONNX graph or an
//! FMI 2.0 co-simulation FMU, for the integrated estimator (`vestim train-estimators`) and for
//! a single network (`vestim train`).
//!
//! A model becomes a [`plan::Plan`] (inputs with units, features, networks in run order with
//! their normalisation, clamping and ensembles, the Fz-to-slip wiring, outputs), and each
//! format translates the plan: [`c`], [`onnx`], [`fmu`]. Every export equals vestim's own
//! output: `vestim estimate` for the integrated estimator (inputs clamped to their training
//! range, ensembles averaged, the validity flags `turning` and `moving`), `vestim predict`
//! for a single network (normalised, not clamped).
//!
//! An export is one folder: its files and `export.json` (what was exported, every input and
//! output with its unit, the files). The folder is built beside its destination and renamed
//! into place, so a failed export leaves nothing half-written; an existing folder is replaced
//! only when it holds a previous export and nothing else.

pub mod c;
pub mod fmu;
pub mod onnx;
pub mod plan;

use crate::estimators::integrated::{self, IntegratedError, IntegratedModel};
use crate::nn::model::{self as nn_model, Model, ModelError};
use plan::{ModelKind, Plan, PlanError, Signal};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The file every export folder holds.
pub const MANIFEST: &str = "export.json";
/// `format` of [`MANIFEST`].
pub const MANIFEST_FORMAT: &str = "vestim-export";
/// Version of [`MANIFEST`].
pub const MANIFEST_VERSION: u32 = 1;
/// The default export name (file names, C prefix, FMU model identifier).
pub const DEFAULT_NAME: &str = "vestim";

/// An export format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// C99 header and source, `double` and `float`.
    C,
    /// ONNX graphs, `double` and `float`.
    Onnx,
    /// An FMI 2.0 co-simulation FMU (sources and a linux64 binary).
    Fmu,
}

impl Format {
    /// Every format.
    pub const ALL: [Format; 3] = [Format::C, Format::Onnx, Format::Fmu];

    /// Its name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Format::C => "c",
            Format::Onnx => "onnx",
            Format::Fmu => "fmu",
        }
    }
}

impl std::str::FromStr for Format {
    type Err = ExportError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Format::ALL
            .into_iter()
            .find(|f| f.as_str() == s)
            .ok_or_else(|| ExportError::UnknownFormat(s.into()))
    }
}

/// An export that cannot be made.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The model file cannot be read.
    #[error("cannot read model file {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// Not JSON at all.
    #[error("{path} is not a vestim model file: {reason}. Export a file written by `vestim train-estimators` or `vestim train`")]
    NotJson {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        reason: String,
    },
    /// JSON of another kind.
    #[error("{path} is {found}, not a model vestim can export: export takes an integrated estimator (`vestim train-estimators`, format \"{}\") or a network (`vestim train`, format \"{}\")", integrated::FORMAT, nn_model::FORMAT)]
    Kind {
        /// The file.
        path: PathBuf,
        /// What it is.
        found: String,
    },
    /// A damaged or old integrated-estimator file.
    #[error(transparent)]
    Integrated(#[from] IntegratedError),
    /// A damaged or old network file.
    #[error(transparent)]
    Network(#[from] ModelError),
    /// The model cannot be exported.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The FMU cannot be built.
    #[error(transparent)]
    Fmu(#[from] fmu::FmuError),
    /// A format name that does not exist.
    #[error("unknown export format {0:?}; the formats are c, onnx and fmu")]
    UnknownFormat(String),
    /// The destination is a file.
    #[error("{0} exists and is not a folder; choose a folder for the export with --out")]
    NotAFolder(PathBuf),
    /// The destination holds other files.
    #[error("{path} already holds files that are not a vestim export ({foreign}); choose a new or empty folder with --out, or move them away")]
    Occupied {
        /// The folder.
        path: PathBuf,
        /// Some of the files, comma-separated.
        foreign: String,
    },
    /// Writing failed.
    #[error("cannot write the export to {path}: {source}")]
    Write {
        /// Where.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
}

/// A model that can be exported.
#[derive(Debug, Clone, PartialEq)]
pub enum ExportModel {
    /// The integrated estimator.
    Integrated(IntegratedModel),
    /// One network.
    Network(Model),
}

impl ExportModel {
    /// Reads a model file of either kind, telling them apart by their `format` field.
    pub fn load(path: &Path) -> Result<Self, ExportError> {
        let text = std::fs::read_to_string(path).map_err(|source| ExportError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_json(&text, path)
    }

    /// Parses a model of either kind; `path` names it in errors.
    pub fn from_json(text: &str, path: &Path) -> Result<Self, ExportError> {
        let v: serde_json::Value =
            serde_json::from_str(text).map_err(|e| ExportError::NotJson {
                path: path.to_path_buf(),
                reason: e.to_string(),
            })?;
        match v.get("format").and_then(|f| f.as_str()) {
            Some(integrated::FORMAT) => Ok(ExportModel::Integrated(IntegratedModel::from_json(
                text,
                &path.display().to_string(),
            )?)),
            Some(nn_model::FORMAT) => Ok(ExportModel::Network(Model::from_json(text, path)?)),
            Some(other) => Err(ExportError::Kind {
                path: path.to_path_buf(),
                found: format!("a \"{other}\" file"),
            }),
            None => Err(ExportError::Kind {
                path: path.to_path_buf(),
                found: "JSON without a \"format\" field".into(),
            }),
        }
    }

    /// The plan of the model under export name `name`.
    pub fn plan(&self, name: &str) -> Result<Plan, PlanError> {
        match self {
            ExportModel::Integrated(m) => Plan::from_integrated(m, name),
            ExportModel::Network(m) => Plan::from_network(m, name),
        }
    }
}

/// One input or output in [`Manifest`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestSignal {
    /// vestim's name (ONNX and FMU variable name).
    pub name: String,
    /// The C struct field.
    pub c_name: String,
    /// Unit.
    pub unit: String,
    /// Meaning.
    pub description: String,
}

impl From<&Signal> for ManifestSignal {
    fn from(s: &Signal) -> Self {
        ManifestSignal {
            name: s.name.clone(),
            c_name: s.ident.clone(),
            unit: s.unit.clone(),
            description: s.description.clone(),
        }
    }
}

/// `export.json`: what an export folder holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`MANIFEST_FORMAT`].
    pub format: String,
    /// [`MANIFEST_VERSION`].
    pub version: u32,
    /// The export format.
    pub export: Format,
    /// The vestim that wrote it.
    pub vestim_version: String,
    /// The model file's name.
    pub model: String,
    /// `integrated` or `network`.
    pub model_kind: String,
    /// The export name (file names, C prefix, FMU model identifier).
    pub name: String,
    /// The files of the export, besides this one.
    pub files: Vec<String>,
    /// Inputs, in C struct, ONNX input and FMU value-reference order.
    pub inputs: Vec<ManifestSignal>,
    /// Outputs, likewise.
    pub outputs: Vec<ManifestSignal>,
    /// Number of network parameters.
    pub parameters: usize,
    /// Values of the state carried between samples ([`plan::Plan::state_size`]); 0 (and
    /// absent) for a static export, whose every sample stands alone. A dynamic export filters
    /// some inputs over time on the input `t`: the C `NAME_state`, the ONNX `state` input and
    /// `state_next` output, the FMU's own state, stepped once per sample in time order.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub state_size: usize,
    /// Bytes of the C export's constant tables, `double` then `float` (C only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c_table_bytes: Option<[usize; 2]>,
    /// ONNX opset (ONNX only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub onnx_opset: Option<i64>,
    /// FMU GUID (FMU only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fmu_guid: Option<String>,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// Files rendered in memory: (file name, bytes).
pub type Files = Vec<(String, Vec<u8>)>;

/// The files of one export, rendered in memory, and the manifest.
pub fn render(plan: &Plan, format: Format, origin: &str) -> Result<(Files, Manifest), ExportError> {
    let mut manifest = Manifest {
        format: MANIFEST_FORMAT.into(),
        version: MANIFEST_VERSION,
        export: format,
        vestim_version: env!("CARGO_PKG_VERSION").into(),
        model: origin.into(),
        model_kind: match plan.kind {
            ModelKind::Integrated => "integrated",
            ModelKind::Network => "network",
        }
        .into(),
        name: plan.name.clone(),
        files: Vec::new(),
        inputs: plan.inputs.iter().map(ManifestSignal::from).collect(),
        outputs: plan
            .outputs
            .iter()
            .map(|o| ManifestSignal::from(&o.signal))
            .collect(),
        parameters: plan.parameter_count(),
        state_size: plan.state_size(),
        c_table_bytes: None,
        onnx_opset: None,
        fmu_guid: None,
    };
    let mut files: Files = Vec::new();
    match format {
        Format::C => {
            let mut bytes = [0; 2];
            for (k, p) in [c::Precision::F64, c::Precision::F32]
                .into_iter()
                .enumerate()
            {
                let code = c::generate(plan, p, origin);
                bytes[k] = code.table_bytes;
                files.push((code.header_name, code.header.into_bytes()));
                files.push((code.source_name, code.source.into_bytes()));
            }
            manifest.c_table_bytes = Some(bytes);
        }
        Format::Onnx => {
            for (elem, suffix) in [(onnx::Elem::F64, ""), (onnx::Elem::F32, "_f32")] {
                files.push((
                    format!("{}{suffix}.onnx", plan.name),
                    onnx::generate(plan, elem, origin),
                ));
            }
            manifest.onnx_opset = Some(onnx::OPSET);
        }
        Format::Fmu => {
            let code = c::generate(plan, c::Precision::F64, origin);
            let guid = fmu::guid(format!("{}{}", code.header, code.source).as_bytes());
            let wrapper = fmu::wrapper_source(plan, &code, &guid);
            let sources = vec![
                ("fmu.c".to_string(), wrapper),
                (code.source_name.clone(), code.source.clone()),
                (code.header_name.clone(), code.header.clone()),
            ];
            let binary = fmu::build_binary(&plan.name, &sources)?;
            let c_files: Vec<&str> = sources
                .iter()
                .map(|(f, _)| f.as_str())
                .filter(|f| f.ends_with(".c"))
                .collect();
            let xml = fmu::model_description(plan, &guid, &c_files);
            let mut entries = vec![("modelDescription.xml".to_string(), xml.into_bytes())];
            entries.push((
                format!("binaries/{}/{}.so", fmu::PLATFORM, plan.name),
                binary,
            ));
            for (f, text) in sources {
                entries.push((format!("sources/{f}"), text.into_bytes()));
            }
            files.push((format!("{}.fmu", plan.name), fmu::archive(&entries)?));
            manifest.fmu_guid = Some(guid);
        }
    }
    manifest.files = files.iter().map(|(f, _)| f.clone()).collect();
    let text = serde_json::to_string_pretty(&manifest).expect("a manifest serialises") + "\n";
    files.push((MANIFEST.into(), text.into_bytes()));
    Ok((files, manifest))
}

/// What [`export`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct Exported {
    /// Every file, the manifest last.
    pub files: Vec<PathBuf>,
    /// The manifest.
    pub manifest: Manifest,
}

/// Exports `model` (read from the file `origin`, whose name goes into the export) as
/// `format` into the folder `out` under the export name `name`.
pub fn export(
    model: &ExportModel,
    origin: &Path,
    format: Format,
    out: &Path,
    name: &str,
) -> Result<Exported, ExportError> {
    let plan = model.plan(name)?;
    let label = origin
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| origin.display().to_string());
    check_destination(out)?;
    let (files, manifest) = render(&plan, format, &label)?;
    let files = write_folder(out, &files)?;
    Ok(Exported { files, manifest })
}

/// Exports the integrated estimator in every format, into `dir/c`, `dir/onnx` and `dir/fmu`
/// (what `vestim reproduce` writes beside `estimators.json`); `model_file` names its origin.
/// Returns every file written.
pub fn export_all(
    model: &IntegratedModel,
    model_file: &Path,
    dir: &Path,
) -> Result<Vec<PathBuf>, ExportError> {
    let model = ExportModel::Integrated(model.clone());
    let mut files = Vec::new();
    for f in Format::ALL {
        files.extend(export(&model, model_file, f, &dir.join(f.as_str()), DEFAULT_NAME)?.files);
    }
    Ok(files)
}

/// Refuses a destination that is a file, or a folder with anything but a previous export.
fn check_destination(out: &Path) -> Result<(), ExportError> {
    let meta = match std::fs::symlink_metadata(out) {
        Ok(m) => m,
        Err(_) => return Ok(()),
    };
    if !meta.is_dir() {
        return Err(ExportError::NotAFolder(out.to_path_buf()));
    }
    let write = |source| ExportError::Write {
        path: out.to_path_buf(),
        source,
    };
    let mut names: Vec<String> = std::fs::read_dir(out)
        .map_err(write)?
        .map(|e| e.map(|e| e.file_name().to_string_lossy().into_owned()))
        .collect::<Result<_, _>>()
        .map_err(write)?;
    names.sort();
    if names.is_empty() {
        return Ok(());
    }
    let listed: Vec<String> = std::fs::read_to_string(out.join(MANIFEST))
        .ok()
        .and_then(|t| serde_json::from_str::<Manifest>(&t).ok())
        .filter(|m| m.format == MANIFEST_FORMAT)
        .map(|m| m.files)
        .unwrap_or_default();
    let foreign: Vec<&String> = names
        .iter()
        .filter(|n| n.as_str() != MANIFEST && !listed.contains(n))
        .collect();
    let is_export = names.iter().any(|n| n == MANIFEST) && !listed.is_empty();
    if !is_export || !foreign.is_empty() {
        let shown: Vec<&str> = if foreign.is_empty() {
            names.iter().map(String::as_str).take(5).collect()
        } else {
            foreign.iter().map(|s| s.as_str()).take(5).collect()
        };
        return Err(ExportError::Occupied {
            path: out.to_path_buf(),
            foreign: shown.join(", "),
        });
    }
    // Anything inside a listed file name that is a folder is not ours either.
    if let Some(n) = names.iter().find(|n| out.join(n).is_dir()) {
        return Err(ExportError::Occupied {
            path: out.to_path_buf(),
            foreign: format!("{n}/"),
        });
    }
    Ok(())
}

static STAGES: AtomicUsize = AtomicUsize::new(0);

/// Writes `files` as the folder `out`: into a fresh sibling folder first, each file synced,
/// then renamed into place (replacing a previous export, which [`check_destination`] has
/// allowed). On failure the sibling is removed and `out` is as it was.
fn write_folder(out: &Path, files: &[(String, Vec<u8>)]) -> Result<Vec<PathBuf>, ExportError> {
    check_destination(out)?;
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "export".into());
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ExportError::Write { path, source }
    };
    std::fs::create_dir_all(&parent).map_err(err(&parent))?;
    let tag = format!(
        "{}-{}",
        std::process::id(),
        STAGES.fetch_add(1, Ordering::Relaxed)
    );
    let stage = parent.join(format!(".{name}.export-{tag}"));
    let old = parent.join(format!(".{name}.old-{tag}"));
    let result = (|| {
        std::fs::create_dir(&stage).map_err(err(&stage))?;
        for (file, bytes) in files {
            let p = stage.join(file);
            let mut f = std::fs::File::create(&p).map_err(err(&p))?;
            f.write_all(bytes).map_err(err(&p))?;
            f.sync_all().map_err(err(&p))?;
        }
        if out.exists() {
            std::fs::rename(out, &old).map_err(err(out))?;
            if let Err(e) = std::fs::rename(&stage, out) {
                let _ = std::fs::rename(&old, out);
                return Err(ExportError::Write {
                    path: out.to_path_buf(),
                    source: e,
                });
            }
            let _ = std::fs::remove_dir_all(&old);
        } else {
            std::fs::rename(&stage, out).map_err(err(out))?;
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_dir_all(&stage);
    }
    result?;
    Ok(files.iter().map(|(f, _)| out.join(f)).collect())
}
