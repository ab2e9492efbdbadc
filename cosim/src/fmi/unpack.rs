//! Unpacking an FMU archive, bounded: at most [`MAX_ENTRIES`] entries and
//! [`MAX_UNPACKED_BYTES`] in all. The sizes the archive declares are
//! checked before anything is written, and each entry is cut off while it
//! inflates should it grow past its declared size (a zip bomb can declare
//! small sizes and inflate to gigabytes). An entry whose name is absolute
//! or has a `..` component (zip slip: it would land outside the unpacked
//! folder), or that is a symbolic link, is refused. Every refusal names
//! the FMU and the entry.

use std::fs;
use std::io::{self, Read, Seek};
use std::path::{Component, Path, PathBuf};

use zip::read::ZipFile;
use zip::ZipArchive;

use super::FmiError;

/// The most entries (files and folders) an FMU may hold: far more than an
/// FMU has (the plant: 3; one with its sources and documentation: a few
/// hundred).
pub const MAX_ENTRIES: usize = 10_000;

/// The most bytes an FMU may unpack to, all entries together: 1 GiB (the
/// plant unpacks to about 10 MB).
pub const MAX_UNPACKED_BYTES: u64 = 1 << 30;

/// Unpacks `archive` (the FMU at `fmu`) into `dir`, within the limits of
/// this module.
pub(super) fn unpack<R: Read + Seek>(
    fmu: &Path,
    archive: &mut ZipArchive<R>,
    dir: &Path,
) -> Result<(), FmiError> {
    let refuse = |entry: Option<&str>, message: String| FmiError::Unpack {
        path: fmu.to_owned(),
        entry: entry.map(str::to_owned),
        message,
    };
    let zip_error = |source| FmiError::Zip {
        path: fmu.to_owned(),
        source,
    };
    if archive.len() > MAX_ENTRIES {
        return Err(refuse(
            None,
            format!(
                "it has {} entries, expected at most {MAX_ENTRIES}",
                archive.len()
            ),
        ));
    }
    // Every name and the declared sizes first: a refused archive writes
    // nothing.
    let mut declared: u64 = 0;
    let mut paths = Vec::with_capacity(archive.len());
    for i in 0..archive.len() {
        let file = archive.by_index_raw(i).map_err(zip_error)?;
        let path = entry_path(&file).map_err(|m| refuse(Some(file.name()), m))?;
        declared = declared.saturating_add(file.size());
        if declared > MAX_UNPACKED_BYTES {
            return Err(refuse(
                Some(file.name()),
                format!(
                    "its declared size of {} bytes takes the FMU's unpacked size to {declared} bytes, \
                     expected at most {MAX_UNPACKED_BYTES} (1 GiB)",
                    file.size()
                ),
            ));
        }
        paths.push(path);
    }
    for (i, relative) in paths.into_iter().enumerate() {
        let mut file = archive.by_index(i).map_err(zip_error)?;
        let target = dir.join(&relative);
        let io_error = |path: &Path| {
            let path = path.to_owned();
            move |source| FmiError::Io { path, source }
        };
        if file.is_dir() {
            fs::create_dir_all(&target).map_err(io_error(&target))?;
            continue;
        }
        if let Some(parent) = target.parent() {
            fs::create_dir_all(parent).map_err(io_error(parent))?;
        }
        let mut out = fs::File::create(&target).map_err(io_error(&target))?;
        let size = file.size();
        let written = io::copy(&mut (&mut file).take(size.saturating_add(1)), &mut out)
            .map_err(|e| refuse(Some(file.name()), format!("cannot inflate it: {e}")))?;
        if written > size {
            return Err(refuse(
                Some(file.name()),
                format!(
                    "it inflates past its declared size of {size} bytes (the archive's sizes are false; \
                     a zip bomb looks like this)"
                ),
            ));
        }
        #[cfg(unix)]
        if let Some(mode) = file.unix_mode() {
            use std::os::unix::fs::PermissionsExt as _;
            fs::set_permissions(&target, fs::Permissions::from_mode(mode & 0o755))
                .map_err(io_error(&target))?;
        }
    }
    Ok(())
}

/// The relative path an entry unpacks to, or why it may not be unpacked.
fn entry_path<R: Read>(file: &ZipFile<'_, R>) -> Result<PathBuf, String> {
    let name = file.name();
    let climbs = name.split(['/', '\\']).any(|part| part == "..");
    let absolute = name.starts_with(['/', '\\'])
        || name.as_bytes().get(1) == Some(&b':')
        || Path::new(name).has_root();
    if absolute || climbs {
        let what = if absolute {
            "an absolute path"
        } else {
            "a `..` in its path"
        };
        return Err(format!(
            "{what}: every entry of an FMU must stay inside the FMU's folder (zip slip)"
        ));
    }
    if file.is_symlink() {
        return Err("a symbolic link: an FMU holds files and folders only".to_owned());
    }
    let path = file
        .enclosed_name()
        .ok_or_else(|| "a name that is not a plain relative path".to_owned())?;
    if path
        .components()
        .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err("a name that is not a plain relative path".to_owned());
    }
    Ok(path)
}
