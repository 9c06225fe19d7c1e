//! Post-processing of one recorded trial: the JSON summary (`summary`) and the at-a-glance PNG
//! (`plot`). Both read the dataset records of `shared::dataset`.

pub mod binaries;
pub mod plot;
pub mod summary;
pub mod teleop;
pub mod trial;
