//! Writing files without ever leaving a half-written one behind.
//!
//! Every output vestim writes goes through [`atomic_write`]: the content is written to a
//! temporary file in the same directory, flushed to disk, and renamed over the destination,
//! so a crash or Ctrl-C leaves either the old file or the new one, never a torn mix.
//!
//! Destinations that are not regular files are written in place instead: `-` is standard
//! output, and an existing device or pipe (`/dev/null`, `/dev/stdout`, a FIFO) is opened and
//! written as it is, never replaced by a regular file.
//!
//! Folders that a command writes as a whole ([`OutputDir`]) are built aside and swapped in
//! when complete, so a folder holds the files of one run only; [`same_file`] lets a command
//! refuse an output that is one of its own inputs.

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// An output file that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {source}{}", display_path(path), hint(source))]
pub struct WriteError {
    /// The destination.
    pub path: PathBuf,
    /// What the operating system said.
    #[source]
    pub source: io::Error,
}

fn display_path(p: &Path) -> String {
    if is_stdout(p) {
        "standard output".into()
    } else {
        p.display().to_string()
    }
}

/// How to fix a write error, in the user's terms.
fn hint(e: &io::Error) -> &'static str {
    match e.kind() {
        io::ErrorKind::StorageFull => ". The device is full: free some space or write elsewhere",
        io::ErrorKind::PermissionDenied => ". Check that the folder is writable",
        io::ErrorKind::NotFound => ". Check that the folder exists",
        io::ErrorKind::BrokenPipe
        | io::ErrorKind::IsADirectory
        | io::ErrorKind::NotADirectory
        | io::ErrorKind::InvalidInput => "",
        _ if e.raw_os_error() == Some(28) => {
            ". The device is full: free some space or write elsewhere"
        }
        _ => ". Check that the folder exists and is writable",
    }
}

/// True for the path `-`, which names standard output.
pub fn is_stdout(path: &Path) -> bool {
    path.as_os_str() == "-"
}

/// True when `path` exists and is neither a regular file nor a folder (a device, a FIFO, a
/// socket): such a destination is written in place.
pub fn is_special(path: &Path) -> bool {
    fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir())
}

/// Writes `path` atomically: `fill` writes the content into a buffered temporary file next to
/// `path`, which is then synced and renamed over `path`. Parent folders are created. The
/// path `-` writes to standard output, and an existing device or pipe is written in place.
pub fn atomic_write<F>(path: &Path, fill: F) -> Result<(), WriteError>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    let wrap = |source| WriteError {
        path: path.to_path_buf(),
        source,
    };
    if is_stdout(path) {
        let stdout = io::stdout();
        let mut w = BufWriter::new(stdout.lock());
        return fill(&mut w).and_then(|()| w.flush()).map_err(wrap);
    }
    if is_special(path) {
        let result = (|| {
            let file = fs::OpenOptions::new().write(true).open(path)?;
            let mut w = BufWriter::new(file);
            fill(&mut w)?;
            w.flush()
        })();
        return result.map_err(wrap);
    }
    if path.is_dir() {
        return Err(wrap(io::Error::new(
            io::ErrorKind::IsADirectory,
            "it is a folder, not a file; name a file",
        )));
    }
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        create_folder(parent).map_err(wrap)?;
    }
    let tmp = temp_path(path);
    let result = (|| {
        let file = File::create(&tmp)?;
        let mut w = BufWriter::new(file);
        fill(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map_err(wrap)
}

/// Creates `dir` and its parents, saying which part of the path is a file when one is.
pub fn create_folder(dir: &Path) -> io::Result<()> {
    for a in dir.ancestors() {
        if a.as_os_str().is_empty() {
            break;
        }
        match fs::metadata(a) {
            Ok(m) if m.is_dir() => break,
            Ok(_) => {
                return Err(io::Error::new(
                    io::ErrorKind::NotADirectory,
                    format!(
                        "{} is a file, not a folder; choose another output path",
                        a.display()
                    ),
                ))
            }
            Err(_) => continue,
        }
    }
    fs::create_dir_all(dir)
}

/// The absolute form of `p` with links resolved where the path exists; a path whose folders
/// do not exist yet (`new/../d.csv`) is first cleaned of `x/..` pairs, as the system will
/// resolve it once `new` is created.
fn resolve(p: &Path) -> Option<PathBuf> {
    if let Ok(c) = fs::canonicalize(p) {
        return Some(c);
    }
    let abs = if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir().ok()?.join(p)
    };
    let mut clean = PathBuf::new();
    for c in abs.components() {
        match c {
            std::path::Component::ParentDir => {
                clean.pop();
            }
            std::path::Component::CurDir => {}
            other => clean.push(other),
        }
    }
    fs::canonicalize(&clean).ok().or_else(|| {
        let parent = fs::canonicalize(clean.parent()?).ok()?;
        Some(parent.join(clean.file_name()?))
    })
}

/// True when `a` and `b` name the same existing file (also through links or `..`).
pub fn same_file(a: &Path, b: &Path) -> bool {
    if is_stdout(a) || is_stdout(b) || is_special(a) || is_special(b) {
        return false;
    }
    #[cfg(unix)]
    {
        // Hard links: two names, one file.
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (fs::metadata(a), fs::metadata(b)) {
            if x.dev() == y.dev() && x.ino() == y.ino() {
                return true;
            }
        }
    }
    match (resolve(a), resolve(b)) {
        (Some(x), Some(y)) => x == y,
        _ => false,
    }
}

/// Refuses a path whose folders include a file (`afile/out.csv`), naming the file.
pub fn check_folders_of(path: &Path) -> Result<(), WriteError> {
    for a in path
        .ancestors()
        .skip(1)
        .filter(|a| !a.as_os_str().is_empty())
    {
        if a.exists() && !a.is_dir() {
            return Err(WriteError {
                path: path.to_path_buf(),
                source: io::Error::new(
                    io::ErrorKind::NotADirectory,
                    format!(
                        "{} is a file, not a folder; choose another output path",
                        a.display()
                    ),
                ),
            });
        }
    }
    Ok(())
}

/// True when `inner` is `dir` or lies inside it (both resolved; `inner` must exist).
pub fn is_within(inner: &Path, dir: &Path) -> bool {
    match (fs::canonicalize(inner), fs::canonicalize(dir)) {
        (Ok(i), Ok(d)) => i.starts_with(d),
        _ => false,
    }
}

/// An output that would overwrite one of the command's inputs.
#[derive(Debug, thiserror::Error)]
#[error("{out_option} {} is also the input {in_option} {}: writing it would replace the input. Choose another output path", .out.display(), .input.display())]
pub struct OutputIsInput {
    /// The output option, e.g. `--out`.
    pub out_option: String,
    /// The output path.
    pub out: PathBuf,
    /// The input option, e.g. `--data`.
    pub in_option: String,
    /// The input path.
    pub input: PathBuf,
}

/// Refuses an output file that is one of `inputs` (option name and path each).
pub fn refuse_output_over_input(
    out_option: &str,
    out: &Path,
    inputs: &[(&str, &Path)],
) -> Result<(), OutputIsInput> {
    for (opt, p) in inputs {
        if same_file(out, p) {
            return Err(OutputIsInput {
                out_option: out_option.into(),
                out: out.to_path_buf(),
                in_option: (*opt).into(),
                input: p.to_path_buf(),
            });
        }
    }
    Ok(())
}

/// Refuses an output folder that holds one of `inputs` or is one (a folder output replaces
/// its whole content).
pub fn refuse_folder_over_input(
    out_option: &str,
    out: &Path,
    inputs: &[(&str, &Path)],
) -> Result<(), OutputIsInput> {
    for (opt, p) in inputs {
        if is_within(p, out) {
            return Err(OutputIsInput {
                out_option: out_option.into(),
                out: out.to_path_buf(),
                in_option: (*opt).into(),
                input: p.to_path_buf(),
            });
        }
    }
    Ok(())
}

/// The marker file that says a folder was written by vestim as a whole.
pub const OUTPUT_MARKER: &str = ".vestim-output";

/// Why an output folder could not be prepared or put in place.
#[derive(Debug, thiserror::Error)]
pub enum OutputDirError {
    /// The path is a file.
    #[error("{} is a file, not a folder; name a folder for the output (or remove the file)", .0.display())]
    NotAFolder(PathBuf),
    /// The folder holds files that vestim did not write.
    #[error("{} already holds files and no {OUTPUT_MARKER} (written by another program, or by an older vestim); the output replaces the whole folder, so name a new or empty folder", .0.display())]
    Foreign(PathBuf),
    /// A file operation failed.
    #[error(transparent)]
    Write(#[from] WriteError),
}

/// A folder written as one consistent set: the command writes into [`OutputDir::path`], a
/// staging folder beside the destination, and [`OutputDir::commit`] swaps it in. A run that
/// fails leaves the previous folder untouched; a rerun never leaves files of an earlier run
/// beside the new ones. Only an empty folder or one that vestim wrote (it holds
/// [`OUTPUT_MARKER`]) is replaced.
#[derive(Debug)]
pub struct OutputDir {
    dest: PathBuf,
    staging: PathBuf,
    old: PathBuf,
}

/// Checks, before any work, that `dest` can become an output folder: it is not a file, and
/// it is absent, empty, or was written by vestim ([`OUTPUT_MARKER`]).
pub fn check_output_folder(dest: &Path) -> Result<(), OutputDirError> {
    for a in dest.ancestors().filter(|a| !a.as_os_str().is_empty()) {
        if a.exists() && !a.is_dir() {
            return Err(OutputDirError::NotAFolder(a.to_path_buf()));
        }
    }
    if dest.is_dir() {
        let empty = fs::read_dir(dest)
            .map_err(|source| WriteError {
                path: dest.to_path_buf(),
                source,
            })?
            .next()
            .is_none();
        if !empty && !dest.join(OUTPUT_MARKER).exists() {
            return Err(OutputDirError::Foreign(dest.to_path_buf()));
        }
    }
    Ok(())
}

impl OutputDir {
    /// Prepares the staging folder for `dest`. Entries named in `keep` (e.g. a resumable
    /// scan) are moved from `dest` into the staging folder, so the new run continues them;
    /// a staging folder left by a killed run is reused for them.
    pub fn begin(dest: &Path, keep: &[&str]) -> Result<Self, OutputDirError> {
        let wrap = |p: &Path| {
            let p = p.to_path_buf();
            move |source| WriteError { path: p, source }
        };
        let name = dest
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".into());
        let parent = match dest.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let staging = parent.join(format!(".{name}.partial"));
        let old = parent.join(format!(".{name}.old"));
        // A swap cut short between its two renames: put the old folder back.
        if !dest.exists() && old.is_dir() {
            fs::rename(&old, dest).map_err(wrap(dest))?;
        }
        check_output_folder(dest)?;
        create_folder(&parent).map_err(wrap(&parent))?;
        if staging.exists() {
            // Left by a killed run: keep only what a rerun continues.
            for e in fs::read_dir(&staging).map_err(wrap(&staging))?.flatten() {
                let n = e.file_name();
                if !keep.iter().any(|k| n == **k) {
                    remove_any(&e.path()).map_err(wrap(&e.path()))?;
                }
            }
        }
        fs::create_dir_all(&staging).map_err(wrap(&staging))?;
        for k in keep {
            let from = dest.join(k);
            if from.exists() {
                let to = staging.join(k);
                if to.exists() {
                    remove_any(&to).map_err(wrap(&to))?;
                }
                fs::rename(&from, &to).map_err(wrap(&from))?;
            }
        }
        Ok(Self {
            dest: dest.to_path_buf(),
            staging,
            old,
        })
    }

    /// Builds `dest` whole: [`Self::begin`], `write` into the staging folder, then
    /// [`Self::commit`]; when `write` fails the staging folder is given up
    /// ([`Self::abort`]) and `dest` stays as it was.
    pub fn build<E>(
        dest: &Path,
        keep: &[&str],
        write: impl FnOnce(&Path) -> Result<(), E>,
    ) -> Result<PathBuf, E>
    where
        E: From<OutputDirError> + From<WriteError>,
    {
        let staged = Self::begin(dest, keep)?;
        if let Err(e) = write(staged.path()) {
            staged.abort(keep);
            return Err(e);
        }
        Ok(staged.commit()?)
    }

    /// Where the command writes its files.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// The destination the folder will have.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Puts the finished folder in place of the destination (the previous content is removed).
    pub fn commit(self) -> Result<PathBuf, WriteError> {
        let wrap = |p: &Path| {
            let p = p.to_path_buf();
            move |source| WriteError { path: p, source }
        };
        atomic_write_bytes(
            &self.staging.join(OUTPUT_MARKER),
            b"written by vestim as one set; the next run replaces this folder\n",
        )?;
        if self.old.exists() {
            remove_any(&self.old).map_err(wrap(&self.old))?;
        }
        if self.dest.exists() {
            fs::rename(&self.dest, &self.old).map_err(wrap(&self.dest))?;
        }
        fs::rename(&self.staging, &self.dest).map_err(wrap(&self.dest))?;
        if self.old.exists() {
            remove_any(&self.old).map_err(wrap(&self.old))?;
        }
        Ok(self.dest)
    }

    /// Gives up: the entries named in `keep` go back to the destination (so a resumable part
    /// survives), the rest of the staging folder is removed, the destination is untouched.
    pub fn abort(self, keep: &[&str]) {
        let _ = fs::create_dir_all(&self.dest);
        for k in keep {
            let from = self.staging.join(k);
            if from.exists() {
                let to = self.dest.join(k);
                if !to.exists() {
                    let _ = fs::rename(&from, &to);
                }
            }
        }
        let _ = remove_any(&self.staging);
        // An empty destination that did not exist before is not left behind.
        let _ = fs::remove_dir(&self.dest);
    }
}

fn remove_any(p: &Path) -> io::Result<()> {
    if p.is_dir() {
        fs::remove_dir_all(p)
    } else {
        fs::remove_file(p)
    }
}

/// Records the files a command wrote into a folder that it shares with other runs (a scan's
/// folder, where results are resumed in place): files listed by an earlier run but not
/// written by this one are removed, so summaries and plots of another set never stay beside
/// the new ones. Files not listed (the user's, or other shards') are never touched.
pub fn update_manifest(dir: &Path, name: &str, written: &[PathBuf]) -> Result<(), WriteError> {
    let manifest = dir.join(name);
    let keep: Vec<String> = written
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    if let Ok(old) = fs::read_to_string(&manifest) {
        for line in old.lines().map(str::trim).filter(|l| !l.is_empty()) {
            let safe = !line.contains('/') && !line.contains('\\') && !line.starts_with('.');
            if safe && !keep.iter().any(|k| k == line) {
                let _ = fs::remove_file(dir.join(line));
            }
        }
    }
    let mut text = keep.join("\n");
    text.push('\n');
    atomic_write_bytes(&manifest, text.as_bytes())
}

/// Writes bytes atomically (see [`atomic_write`]).
pub fn atomic_write_bytes(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    atomic_write(path, |w| w.write_all(bytes))
}

/// Writes several files as one set: each is written whole beside its path first, and only
/// when every one is written are they renamed into place. A write that fails (a full disk)
/// leaves every path as it was and no temporary file.
pub fn write_all_or_none(files: &[(&Path, &[u8])]) -> Result<(), WriteError> {
    // One file, standard output or a device: written as `atomic_write` writes them.
    if files.len() == 1 || files.iter().any(|(p, _)| is_stdout(p) || is_special(p)) {
        for (p, bytes) in files {
            atomic_write_bytes(p, bytes)?;
        }
        return Ok(());
    }
    // A destination no file can be renamed over fails before anything is written.
    if let Some((p, _)) = files.iter().find(|(p, _)| p.is_dir()) {
        return Err(WriteError {
            path: p.to_path_buf(),
            source: io::Error::new(
                io::ErrorKind::IsADirectory,
                "a folder is in the way; remove it or choose another output name",
            ),
        });
    }
    let staged: Vec<PathBuf> = files.iter().map(|(p, _)| temp_path(p)).collect();
    let clean = |upto: usize| {
        for s in &staged[..upto] {
            let _ = fs::remove_file(s);
        }
    };
    for (k, ((path, bytes), s)) in files.iter().zip(&staged).enumerate() {
        if let Err(e) = atomic_write_bytes(s, bytes) {
            clean(k);
            return Err(WriteError {
                path: path.to_path_buf(),
                source: e.source,
            });
        }
    }
    // Renames within a folder: they do not fail short of the folder vanishing.
    for ((path, _), s) in files.iter().zip(&staged) {
        if let Err(source) = fs::rename(s, path) {
            clean(files.len());
            return Err(WriteError {
                path: path.to_path_buf(),
                source,
            });
        }
    }
    Ok(())
}

/// The temporary sibling used while writing `path`: `.<name>.<pid>.<n>.tmp`, with `n` counting
/// this process's writes, so that two threads writing one path never share a file.
fn temp_path(path: &Path) -> PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static WRITES: AtomicU64 = AtomicU64::new(0);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = WRITES.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.{}.{n}.tmp", std::process::id()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("vestim-fsio-{}-{name}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn writes_and_replaces_whole_files() {
        let dir = scratch("replace");
        let p = dir.join("a.txt");
        atomic_write_bytes(&p, b"first").unwrap();
        atomic_write_bytes(&p, b"second").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"second");
        assert_eq!(leftovers(&dir), Vec::<String>::new());
    }

    #[test]
    fn a_failing_writer_leaves_the_old_file_intact() {
        let dir = scratch("fail");
        let p = dir.join("b.txt");
        atomic_write_bytes(&p, b"old").unwrap();
        let err = atomic_write(&p, |w| {
            w.write_all(b"partial")?;
            Err(io::Error::other("interrupted"))
        });
        assert!(err.is_err());
        assert_eq!(fs::read(&p).unwrap(), b"old");
        assert_eq!(leftovers(&dir), Vec::<String>::new());
    }

    /// Temporary files left in `dir`.
    fn leftovers(dir: &Path) -> Vec<String> {
        fs::read_dir(dir)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect()
    }

    #[test]
    fn a_set_of_files_is_written_whole_or_not_at_all() {
        let dir = scratch("set");
        let (a, b) = (dir.join("m.seed-1.json"), dir.join("m.seed-2.json"));
        atomic_write_bytes(&a, b"old 1").unwrap();
        write_all_or_none(&[(&a, b"new 1"), (&b, b"new 2")]).unwrap();
        assert_eq!(fs::read(&a).unwrap(), b"new 1");
        assert_eq!(fs::read(&b).unwrap(), b"new 2");
        // The second cannot be written (its folder is a file): the first keeps its old bytes.
        let blocked = dir.join("afile");
        atomic_write_bytes(&blocked, b"x").unwrap();
        let e = write_all_or_none(&[(&a, b"newer 1"), (&blocked.join("m.json"), b"2")]);
        assert!(e.is_err());
        assert_eq!(fs::read(&a).unwrap(), b"new 1");
        assert_eq!(leftovers(&dir), Vec::<String>::new());
        // A folder in the way of the second: refused before the first is replaced.
        let folder = dir.join("m.seed-3.json");
        fs::create_dir_all(&folder).unwrap();
        let e = write_all_or_none(&[(&a, b"newest 1"), (&folder, b"3")]).unwrap_err();
        assert!(e.to_string().contains("folder is in the way"), "{e}");
        assert_eq!(fs::read(&a).unwrap(), b"new 1");
        // A device is written in place, never renamed over.
        write_all_or_none(&[(&a, b"new 1"), (Path::new("/dev/null"), b"x")]).unwrap();
        assert!(is_special(Path::new("/dev/null")));
    }

    #[test]
    fn temporary_names_differ_per_write() {
        let p = Path::new("x/a.csv");
        assert_ne!(temp_path(p), temp_path(p));
    }

    #[cfg(unix)]
    #[test]
    fn a_hard_link_to_an_input_is_the_same_file() {
        let dir = scratch("link");
        let a = dir.join("in.csv");
        let b = dir.join("other-name.csv");
        let _ = fs::remove_file(&b);
        atomic_write_bytes(&a, b"t\n").unwrap();
        fs::hard_link(&a, &b).unwrap();
        assert!(same_file(&a, &b));
        let e = refuse_output_over_input("--out", &b, &[("--data", &a)]).unwrap_err();
        assert!(e.to_string().contains("would replace the input"), "{e}");
        assert!(!same_file(&a, &dir.join("third.csv")));
    }
}
