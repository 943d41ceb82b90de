//! Reading the text files a user names (scenes and sweeps), within a size: a file larger than
//! any scene or sweep, a device or a pipe that never ends is refused instead of filling memory.

use std::io::{self, Read};
use std::path::Path;

/// Largest scene or sweep file, in bytes: a sweep that lists every value of a
/// [`crate::sweep::MAX_SCENES`]-value axis by hand takes about 140 MB.
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// The text of the file at `path`, refused (`InvalidData`, naming the limit) beyond
/// [`MAX_INPUT_BYTES`] or when it is not UTF-8.
pub fn read_text(path: &Path) -> io::Result<String> {
    let mut text = String::new();
    std::fs::File::open(path)?.take(MAX_INPUT_BYTES + 1).read_to_string(&mut text)?;
    if text.len() as u64 > MAX_INPUT_BYTES {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!("larger than {} MiB, more than any scene or sweep", MAX_INPUT_BYTES >> 20),
        ));
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A device that never ends is refused after the limit, not read until memory runs out.
    #[test]
    fn an_endless_file_is_refused_at_the_limit() {
        let e = read_text(Path::new("/dev/zero")).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::InvalidData);
        assert!(e.to_string().contains("256 MiB"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.toml");
        std::fs::write(&path, "slope_deg = 20.0\n").unwrap();
        assert_eq!(read_text(&path).unwrap(), "slope_deg = 20.0\n");
    }
}
