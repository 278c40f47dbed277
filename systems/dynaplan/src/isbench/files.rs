//! The importer's file access: it reads only regular files of bounded size (a FIFO, a device
//! such as `/dev/zero`, or a file over the limit is refused with its path), writes only inside
//! `--out` without following a symlink there, and never replaces a file without `--force`.

use std::io::{Read, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

/// Largest input file read (task JSON, BDDL problem) by default: 16 MiB (the real files are a
/// few kB).
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// Read a regular file of at most `max` bytes as UTF-8. The file is opened non-blocking (a
/// FIFO does not hang the open) and checked on the open handle: anything but a regular file
/// is refused, and so is one longer than `max` (also when it grows while being read).
pub fn read_input(path: &Path, max: u64) -> Result<String, String> {
    let shown = path.display();
    let f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)
        .map_err(|e| format!("cannot read {shown}: {e}"))?;
    let meta = f
        .metadata()
        .map_err(|e| format!("cannot read {shown}: {e}"))?;
    if !meta.is_file() {
        return Err(format!(
            "cannot read {shown}: not a regular file ({}); refused",
            kind_of(&meta.file_type())
        ));
    }
    if meta.len() > max {
        return Err(format!(
            "cannot read {shown}: {} bytes, over the {max}-byte limit for an input file",
            meta.len()
        ));
    }
    let mut buf = Vec::with_capacity(meta.len() as usize);
    f.take(max + 1)
        .read_to_end(&mut buf)
        .map_err(|e| format!("cannot read {shown}: {e}"))?;
    if buf.len() as u64 > max {
        return Err(format!(
            "cannot read {shown}: over the {max}-byte limit for an input file (it grew while \
             being read)"
        ));
    }
    String::from_utf8(buf).map_err(|e| format!("cannot read {shown}: not UTF-8 text ({e})"))
}

fn kind_of(t: &std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a file"
    }
}

/// Why a write inside `--out` was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WriteRefused {
    pub path: PathBuf,
    pub reason: String,
}

/// What is at `path` now, without following a symlink: None (nothing), Some(true) (a
/// symlink), Some(false) (anything else).
fn present(path: &Path) -> Option<bool> {
    std::fs::symlink_metadata(path)
        .ok()
        .map(|m| m.file_type().is_symlink())
}

/// Whether writing `path` would replace something (a file, or a symlink, which is never
/// followed).
pub fn exists(path: &Path) -> bool {
    present(path).is_some()
}

/// A directory inside `--out` to write into: created if missing; refused if it is a symlink
/// or not a directory (writing through it could leave `--out`).
pub fn ensure_dir(path: &Path) -> Result<(), WriteRefused> {
    let refuse = |reason: String| WriteRefused {
        path: path.to_path_buf(),
        reason,
    };
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => Err(refuse(
            "is a symlink; the importer writes only real folders inside --out".into(),
        )),
        Ok(m) if !m.is_dir() => Err(refuse("exists and is not a folder".into())),
        Ok(_) => Ok(()),
        Err(_) => std::fs::create_dir_all(path).map_err(|e| refuse(e.to_string())),
    }
}

/// Write `bytes` to a new regular file at `path`, never through a symlink. Something already
/// there is refused unless `force`, which removes it first (a symlink itself, not its target).
pub fn write_new(path: &Path, bytes: &[u8], force: bool) -> Result<(), WriteRefused> {
    let refuse = |reason: String| WriteRefused {
        path: path.to_path_buf(),
        reason,
    };
    match present(path) {
        Some(_) if !force => {
            return Err(refuse(
                "already exists; the importer does not replace files without --force".into(),
            ));
        }
        Some(_) => {
            std::fs::remove_file(path).map_err(|e| refuse(format!("cannot replace: {e}")))?
        }
        None => {}
    }
    // O_EXCL | O_NOFOLLOW: a symlink planted between the check and the open is not followed.
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)
        .map_err(|e| refuse(e.to_string()))?;
    f.write_all(bytes).map_err(|e| refuse(e.to_string()))
}

/// Copy a regular file to a new file at `dest` (as [`write_new`]).
pub fn copy_new(from: &Path, dest: &Path, force: bool) -> Result<(), WriteRefused> {
    let bytes = std::fs::read(from).map_err(|e| WriteRefused {
        path: from.to_path_buf(),
        reason: e.to_string(),
    })?;
    write_new(dest, &bytes, force)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn special_files_and_oversized_files_are_refused_with_their_path() {
        let e = read_input(Path::new("/dev/zero"), 1024).unwrap_err();
        assert!(
            e.contains("/dev/zero") && e.contains("character device"),
            "{e}"
        );
        let dir = std::env::temp_dir().join(format!("dynaplan-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let big = dir.join("big.json");
        std::fs::write(&big, vec![b' '; 2048]).unwrap();
        let e = read_input(&big, 1024).unwrap_err();
        assert!(
            e.contains("big.json") && e.contains("1024-byte limit"),
            "{e}"
        );
        assert_eq!(read_input(&big, 4096).unwrap().len(), 2048);
        let e = read_input(&dir, 1024).unwrap_err();
        assert!(e.contains("a directory"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
