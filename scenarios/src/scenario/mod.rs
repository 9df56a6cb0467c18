//! The scenario file: its schema (`schema`), loading with `--set` overrides and errors
//! located by file, line and column (`load`), validation, one validator per section
//! (`validate`), and the world, protocol and hardware built from it (`build`).

pub mod build;
pub mod load;
pub mod schema;
pub mod validate;
