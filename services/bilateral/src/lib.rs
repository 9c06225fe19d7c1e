//! The `bilateral` command's library: sets of trials through the real processes (`set`,
//! `trial`), and the post-processing of one recorded trial — the JSON summary (`summary`) and
//! the at-a-glance PNG (`plot`), both reading the dataset records of `shared::dataset`.

pub mod binaries;
pub mod conformance;
pub mod demonstration;
pub mod eval;
pub mod eval_plot;
pub mod eval_table;
pub mod jitter;
pub mod model;
pub mod plot;
pub mod reporting;
pub mod set;
pub mod summary;
pub mod trial;
