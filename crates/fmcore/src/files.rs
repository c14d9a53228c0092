//! Opening input files: regular files only. A FIFO would block a reader forever and a device
//! such as `/dev/zero` would feed it without end, so they are refused before any byte is read.
use std::fs::File;
use std::path::Path;

use crate::error::{CoreError, ErrorKind, ParseError};

/// Opens `path` for reading if it is a regular file (symbolic links followed). On Unix the file is
/// opened non-blocking, so that opening a FIFO without a writer returns at once, and checked with
/// `fstat` on the open descriptor (no race with a file swapped in between).
pub fn open_regular(path: &Path) -> Result<File, CoreError> {
    #[cfg(unix)]
    let f = {
        use std::os::unix::fs::OpenOptionsExt;
        std::fs::OpenOptions::new().read(true).custom_flags(libc::O_NONBLOCK | libc::O_CLOEXEC).open(path)?
    };
    #[cfg(not(unix))]
    let f = File::open(path)?;
    let ft = f.metadata()?.file_type();
    if ft.is_file() {
        #[cfg(unix)]
        {
            // back to blocking reads (regular files ignore the flag, but say what is meant)
            use std::os::fd::AsRawFd;
            let fd = f.as_raw_fd();
            unsafe {
                let fl = libc::fcntl(fd, libc::F_GETFL);
                if fl >= 0 {
                    libc::fcntl(fd, libc::F_SETFL, fl & !libc::O_NONBLOCK);
                }
            }
        }
        return Ok(f);
    }
    Err(ParseError::new(ErrorKind::NotRegular, what(&ft), 0, 0).into())
}

fn what(ft: &std::fs::FileType) -> String {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if ft.is_fifo() {
            return "a FIFO (named pipe), not a regular file: reading it could wait forever".into();
        }
        if ft.is_char_device() {
            return "a character device, not a regular file: reading it could never end".into();
        }
        if ft.is_block_device() {
            return "a block device, not a regular file".into();
        }
        if ft.is_socket() {
            return "a socket, not a regular file".into();
        }
    }
    if ft.is_dir() {
        return "a folder, not a motion file".into();
    }
    "not a regular file".into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regular_files_only() {
        let dir = std::env::temp_dir().join(format!("fmcore-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let reg = dir.join("a.bvh");
        std::fs::write(&reg, b"HIERARCHY\n").unwrap();
        assert!(open_regular(&reg).is_ok());
        for (p, word) in [(Path::new("/dev/zero"), "character device"), (dir.as_path(), "folder")] {
            match open_regular(p) {
                Err(CoreError::Parse(e)) => assert!(e.kind == ErrorKind::NotRegular && e.message.contains(word)),
                _ => panic!("{p:?} must be refused"),
            }
        }
        #[cfg(unix)]
        {
            let fifo = dir.join("x.bvh");
            let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
            assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
            match open_regular(&fifo) {
                Err(CoreError::Parse(e)) => assert!(e.message.contains("FIFO")),
                _ => panic!("a FIFO must be refused, at once"),
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
