//! Reading an input file with bounds: a regular file only (a device such as
//! `/dev/zero` or a FIFO would never end, or never start), and at most a
//! given number of bytes (a wrong file must not fill the memory).

use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

/// One mebibyte, the unit the caps are stated in.
pub const MIB: u64 = 1 << 20;

/// The most a network file may hold: 64 MiB (a 10 000-building network is
/// about 12 MiB).
pub const MAX_NETWORK_FILE_BYTES: u64 = 64 * MIB;

/// Reads the whole regular file at `path`, refusing anything else (checked
/// before opening, so a FIFO is not waited on, and again on the open file)
/// and anything larger than `max_bytes` (also when it grows while read).
/// The errors say which, with the cap, for the caller to attach the path.
pub fn read_bounded(path: &Path, max_bytes: u64) -> io::Result<Vec<u8>> {
    let not_regular = || {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            "not a regular file (a directory, device or FIFO): refused before reading",
        )
    };
    let too_large = |size: &str| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "{size} bytes, more than the {} allowed for this file",
                cap_text(max_bytes)
            ),
        )
    };
    if !std::fs::metadata(path)?.is_file() {
        return Err(not_regular());
    }
    let file = File::open(path)?;
    let metadata = file.metadata()?;
    if !metadata.is_file() {
        return Err(not_regular());
    }
    if metadata.len() > max_bytes {
        return Err(too_large(&metadata.len().to_string()));
    }
    let mut bytes = Vec::new();
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_large("over"));
    }
    Ok(bytes)
}

/// [`read_bounded`], as UTF-8 text.
pub fn read_bounded_text(path: &Path, max_bytes: u64) -> io::Result<String> {
    String::from_utf8(read_bounded(path, max_bytes)?)
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, format!("not UTF-8 text: {e}")))
}

/// A cap in words: `64 MiB`, or bytes when not a whole number of MiB.
pub fn cap_text(max_bytes: u64) -> String {
    if max_bytes >= MIB && max_bytes % MIB == 0 {
        format!("{} MiB", max_bytes / MIB)
    } else {
        format!("{max_bytes} bytes")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("models-file-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("scratch directory");
        dir
    }

    #[test]
    fn a_small_regular_file_is_read_whole() {
        let dir = scratch("small");
        let path = dir.join("x.json");
        std::fs::write(&path, b"{}\n").expect("write");
        assert_eq!(read_bounded(&path, 3).expect("read"), b"{}\n");
        let err = read_bounded(&path, 2).expect_err("too large");
        assert!(
            err.to_string().contains("3 bytes, more than the 2 bytes"),
            "{err}"
        );
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn devices_and_directories_are_refused_before_reading() {
        for path in [Path::new("/dev/zero"), Path::new("/")] {
            let err = read_bounded(path, MIB).expect_err("not regular");
            assert_eq!(err.kind(), io::ErrorKind::InvalidInput, "{err}");
            assert!(err.to_string().contains("not a regular file"), "{err}");
        }
    }

    #[test]
    fn caps_read_in_mebibytes() {
        assert_eq!(cap_text(64 * MIB), "64 MiB");
        assert_eq!(cap_text(1000), "1000 bytes");
    }
}
