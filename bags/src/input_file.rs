//! Checks on the files a user names before they are read: bags, metadata.yaml and mapping files
//! are read from regular files only (opening a FIFO blocks until someone writes to it, and a
//! device such as /dev/zero never ends), and the small text files have a size cap.

use std::io::Read;
use std::path::Path;

use crate::error::BagError;

/// The largest mapping file read (a mapping names a few topics and fields: kilobytes).
pub const MAX_MAPPING_BYTES: u64 = 1 << 20;
/// The largest metadata.yaml read (rosbag2's are kilobytes, a few megabytes for huge splits).
pub const MAX_METADATA_BYTES: u64 = 64 << 20;

/// What `path` is when it exists and is not a regular file (symbolic links followed): "a FIFO",
/// "a character device", ...; `None` for a regular file, a folder or a path that cannot be
/// inspected (reading it then reports why).
pub fn special_kind(path: &Path) -> Option<&'static str> {
    let file_type = std::fs::metadata(path).ok()?.file_type();
    if file_type.is_file() || file_type.is_dir() {
        return None;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if file_type.is_fifo() {
            return Some("a FIFO (named pipe)");
        }
        if file_type.is_char_device() {
            return Some("a character device");
        }
        if file_type.is_block_device() {
            return Some("a block device");
        }
        if file_type.is_socket() {
            return Some("a socket");
        }
    }
    Some("not a regular file")
}

/// An error for a FIFO, device or socket where a regular file is needed.
pub fn check_regular(path: &Path, what: &str) -> Result<(), BagError> {
    match special_kind(path) {
        None => Ok(()),
        Some(kind) => Err(BagError::InputFile {
            path: path.to_path_buf(),
            reason: format!("is {kind}; {what} is read from a regular file only"),
        }),
    }
}

/// The text of the regular file `path`, refused beyond `max_bytes` (checked while reading too,
/// so a file that grows meanwhile is cut off and refused, not read without end).
pub fn read_text_capped(path: &Path, what: &str, max_bytes: u64) -> Result<String, BagError> {
    check_regular(path, what)?;
    let file = std::fs::File::open(path).map_err(|e| BagError::io(path, e))?;
    let too_big = |size: String| BagError::InputFile {
        path: path.to_path_buf(),
        reason: format!(
            "{size} bytes, more than the {max_bytes} bytes {what} may have: is this the right file?"
        ),
    };
    let size = file.metadata().map_err(|e| BagError::io(path, e))?.len();
    if size > max_bytes {
        return Err(too_big(size.to_string()));
    }
    let mut bytes = Vec::with_capacity(size as usize);
    file.take(max_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| BagError::io(path, e))?;
    if bytes.len() as u64 > max_bytes {
        return Err(too_big(format!("over {max_bytes}")));
    }
    String::from_utf8(bytes).map_err(|e| BagError::InputFile {
        path: path.to_path_buf(),
        reason: format!(
            "{what} is not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_and_big_files_are_refused_by_name() {
        let error = read_text_capped(Path::new("/dev/zero"), "a mapping file", 1024)
            .unwrap_err()
            .to_string();
        assert_eq!(
            error,
            "/dev/zero: is a character device; a mapping file is read from a regular file only"
        );
        let dir = tempfile::tempdir().unwrap();
        let big = dir.path().join("big.toml");
        std::fs::write(&big, vec![b'#'; 2048]).unwrap();
        let error = read_text_capped(&big, "a mapping file", 1024)
            .unwrap_err()
            .to_string();
        assert!(
            error.ends_with(
                "big.toml: 2048 bytes, more than the 1024 bytes a mapping file may have: is this \
                 the right file?"
            ),
            "{error}"
        );
        std::fs::write(&big, "[[state]]\n").unwrap();
        assert_eq!(
            read_text_capped(&big, "a mapping file", 1024).unwrap(),
            "[[state]]\n"
        );
        assert_eq!(special_kind(dir.path()), None);
        assert_eq!(special_kind(&dir.path().join("missing")), None);
    }
}
