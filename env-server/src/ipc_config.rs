//! Which iceoryx2 config a server and its clients use.
//!
//! Both sides must agree on the root folder and the file prefix, or they do
//! not see each other. Neither iceoryx2 nor tensiongym needs a config file:
//! without one, iceoryx2 looks for its own (`config/iceoryx2.toml` under
//! the working directory, the user's, then `/etc/iceoryx2/iceoryx2.toml`)
//! and otherwise uses its defaults (root `/tmp/iceoryx2/`). A config file
//! named by [`CONFIG_VARIABLE`] (or by the server's `--iceoryx2-config`)
//! takes precedence; the test suite uses one to keep to a root of its own.

use std::path::Path;

use iceoryx2::config::Config;
use iceoryx2::prelude::{FilePath, SemanticString};

/// The environment variable naming an iceoryx2 TOML config file, read by
/// the server, the Rust client and the Python client alike.
pub const CONFIG_VARIABLE: &str = "TENSIONGYM_IOX2_CONFIG";

/// The config in file `path`, else in the file [`CONFIG_VARIABLE`] names,
/// else iceoryx2's own.
pub fn load(path: Option<&Path>) -> Result<Config, String> {
    // iceoryx2 warns when it finds no config file of its own; say only
    // what matters.
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let from_variable = std::env::var_os(CONFIG_VARIABLE).filter(|v| !v.is_empty());
    let Some(path) = path
        .map(Path::to_path_buf)
        .or(from_variable.map(Into::into))
    else {
        return Ok(Config::global_config().clone());
    };
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("cannot read the iceoryx2 config {}: {e}", path.display()))?;
    // iceoryx2 reports a bad file only through its log; parse it here to
    // say what is wrong.
    toml::from_str::<toml::Table>(&text)
        .map_err(|e| format!("the iceoryx2 config {} is not TOML: {e}", path.display()))?;
    let file = FilePath::new(path.as_os_str().as_encoded_bytes())
        .map_err(|e| format!("the iceoryx2 config path {}: {e:?}", path.display()))?;
    Config::from_file(&file).map_err(|e| {
        format!(
            "the iceoryx2 config {} is not a valid iceoryx2 config: {e:?}",
            path.display()
        )
    })
}
