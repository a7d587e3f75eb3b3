//! Reading the input files a user names (configuration, rule bases): only regular files, and
//! at most a cap of bytes.
//!
//! Invariants: a FIFO, a character device (`/dev/zero`, a terminal) or a directory is refused
//! from its metadata before a byte is read, so loading never blocks and never reads without
//! end; a regular file is read through `take(max + 1)`, so a file that grows while it is read
//! is still bounded. The size reported for a file that is too large is its length on disk.
//! Start-up only: never on the rt path.

use std::fmt;
use std::io::Read as _;
use std::os::unix::fs::OpenOptionsExt as _;
use std::path::Path;

/// Why a file could not be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ReadFileError {
    /// The operating system refused (not found, permissions, …).
    Io {
        /// The kind of failure.
        kind: std::io::ErrorKind,
        /// The operating system's words.
        reason: String,
    },
    /// The path names something other than a regular file.
    NotRegular {
        /// What it is instead (`a FIFO`, `a character device`, …).
        what: &'static str,
    },
    /// The file is larger than the cap.
    TooLarge {
        /// Its length [bytes].
        bytes: u64,
        /// The cap [bytes].
        max: u64,
    },
}

impl fmt::Display for ReadFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { reason, .. } => write!(f, "{reason}"),
            Self::NotRegular { what } => write!(f, "not a regular file ({what})"),
            Self::TooLarge { bytes, max } => {
                write!(f, "too large ({bytes} bytes; at most {max} bytes)")
            }
        }
    }
}

impl std::error::Error for ReadFileError {}

impl From<std::io::Error> for ReadFileError {
    fn from(e: std::io::Error) -> Self {
        Self::Io {
            kind: e.kind(),
            reason: e.to_string(),
        }
    }
}

/// What a file type is, in words.
fn describe(t: std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt as _;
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

/// Read the regular file at `path`, at most `max` bytes.
///
/// # Errors
/// See [`ReadFileError`].
pub fn read_regular(path: &Path, max: u64) -> Result<Vec<u8>, ReadFileError> {
    // O_NONBLOCK: opening a FIFO with no writer must not block; the metadata check below then
    // refuses it. Reads of a regular file ignore the flag.
    let f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)?;
    let meta = f.metadata()?;
    if !meta.file_type().is_file() {
        return Err(ReadFileError::NotRegular {
            what: describe(meta.file_type()),
        });
    }
    if meta.len() > max {
        return Err(ReadFileError::TooLarge {
            bytes: meta.len(),
            max,
        });
    }
    let mut bytes = Vec::new();
    f.take(max + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(ReadFileError::TooLarge {
            bytes: bytes.len() as u64,
            max,
        });
    }
    Ok(bytes)
}

/// [`read_regular`] as UTF-8 text.
///
/// # Errors
/// See [`ReadFileError`]; text that is not UTF-8 is an `Io` error of kind `InvalidData`.
pub fn read_regular_text(path: &Path, max: u64) -> Result<String, ReadFileError> {
    let bytes = read_regular(path, max)?;
    String::from_utf8(bytes).map_err(|e| ReadFileError::Io {
        kind: std::io::ErrorKind::InvalidData,
        reason: format!("not UTF-8 text ({e})"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_regular_file_under_the_cap_is_read() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("a.toml");
        std::fs::write(&p, b"x = 1\n").expect("write");
        assert_eq!(read_regular(&p, 6).expect("read"), b"x = 1\n");
        assert_eq!(
            read_regular(&p, 5),
            Err(ReadFileError::TooLarge { bytes: 6, max: 5 })
        );
    }

    #[test]
    fn dev_zero_and_a_directory_are_refused_without_reading() {
        assert_eq!(
            read_regular(Path::new("/dev/zero"), 1 << 20),
            Err(ReadFileError::NotRegular {
                what: "a character device"
            })
        );
        let dir = tempfile::tempdir().expect("tmp");
        assert!(matches!(
            read_regular(dir.path(), 1 << 20),
            Err(ReadFileError::NotRegular { .. } | ReadFileError::Io { .. })
        ));
    }

    #[test]
    fn a_fifo_without_a_writer_is_refused_at_once() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("fifo");
        nix::unistd::mkfifo(&p, nix::sys::stat::Mode::S_IRWXU).expect("mkfifo");
        assert_eq!(
            read_regular(&p, 1 << 20),
            Err(ReadFileError::NotRegular { what: "a FIFO" })
        );
    }
}
