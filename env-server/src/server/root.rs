//! The iceoryx2 root directory must be this user's own.
//!
//! iceoryx2 keeps its node and service files under one root (default
//! `/tmp/iceoryx2/`) and creates it mode 0750. If another user created it
//! first (after a reboot, say) with mode 0777, a server started in it
//! would work, and that user could delete the service files under it, so
//! that every client sees "no server". So the server refuses to start in a
//! root, or a `nodes`/`services` folder under it, that belongs to someone
//! else or that others may write to.

use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use iceoryx2::config::Config;

/// Checks `config`'s root and the folders iceoryx2 keeps in it (those that
/// exist yet; iceoryx2 creates the others with safe modes).
pub fn check(config: &Config) -> Result<(), String> {
    let root = PathBuf::from(config.global.root_path().to_string());
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    for dir in [root.clone(), root.join("nodes"), root.join("services")] {
        check_dir(&dir, me)?;
    }
    Ok(())
}

fn check_dir(dir: &Path, me: u32) -> Result<(), String> {
    let meta = match std::fs::symlink_metadata(dir) {
        Ok(meta) => meta,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => {
            return Err(format!(
                "cannot inspect the iceoryx2 folder {}: {e}",
                dir.display()
            ));
        }
    };
    let advice = "start the server with --iceoryx2-config naming a config whose \
                  global.root-path is a folder of your own (or remove the folder)";
    if !meta.is_dir() {
        return Err(format!(
            "the iceoryx2 folder {} is not a directory; {advice}",
            dir.display()
        ));
    }
    if meta.uid() != me {
        return Err(format!(
            "the iceoryx2 folder {} belongs to user {}, not to this user ({me}): \
             its owner could remove this server's files; {advice}",
            dir.display(),
            meta.uid()
        ));
    }
    if meta.mode() & 0o022 != 0 {
        return Err(format!(
            "the iceoryx2 folder {} is writable by others (mode {:o}): they could remove \
             this server's files; {advice}",
            dir.display(),
            meta.mode() & 0o777
        ));
    }
    Ok(())
}
