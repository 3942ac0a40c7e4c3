//! Durable file-system helpers: checked close, directory fsync, hashing writer.

use std::fs::File;
use std::io::{self, Write};
use std::path::Path;

use crate::error::CheckpointError;

/// Closes `file`, reporting the error `close(2)` returns (std's `Drop` discards it; on
/// network file systems close is where a deferred write error can surface).
pub(crate) fn close_checked(
    file: File,
    path: &Path,
    action: &'static str,
) -> Result<(), CheckpointError> {
    #[cfg(unix)]
    {
        use std::os::fd::IntoRawFd;
        let fd = file.into_raw_fd();
        // SAFETY: `fd` was just released by `into_raw_fd`, so we own it and it is closed
        // exactly once. On Linux the descriptor is freed even when close fails, so it
        // is not retried (retrying could close a descriptor reused by another thread).
        let rc = unsafe { libc::close(fd) };
        if rc != 0 {
            return Err(CheckpointError::io(
                action,
                path,
                io::Error::last_os_error(),
            ));
        }
        Ok(())
    }
    #[cfg(not(unix))]
    {
        let _ = (path, action);
        drop(file);
        Ok(())
    }
}

/// Fsyncs a directory so that a rename or unlink inside it is durable.
pub(crate) fn sync_dir(dir: &Path) -> Result<(), CheckpointError> {
    #[cfg(unix)]
    {
        let d = File::open(dir).map_err(|e| CheckpointError::io("open directory", dir, e))?;
        d.sync_all()
            .map_err(|e| CheckpointError::io("fsync directory", dir, e))?;
        close_checked(d, dir, "close directory")
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

/// A writer that computes the CRC-32 and the length of everything passed through it.
///
/// It sits *under* the `BufWriter`, so it hashes large chunks (fast SIMD path) rather than
/// the 8-byte pieces the encoder produces.
pub(crate) struct HashingWriter<W> {
    pub inner: W,
    pub hasher: crc32fast::Hasher,
    pub written: u64,
}

impl<W: Write> Write for HashingWriter<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hasher.update(&buf[..n]);
        self.written += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}
