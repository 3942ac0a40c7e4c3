//! One module per subcommand.

pub mod cancel;
pub mod import;
pub mod list;
pub mod logs;
pub mod resume;
pub mod run;
pub mod serve;
pub mod show;
pub mod submit;
pub mod watch;
