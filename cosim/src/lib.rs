//! The DHN co-simulation master and its command line `dhn` (SPEC §4).
//!
//! For now it packs the plant FMU ([`write_fmu`]): the network file, the
//! generated `modelDescription.xml` and the `plant-fmu` shared library. The
//! master proper, which talks to the plant only through the FMU it loads,
//! comes later.
#![forbid(unsafe_code)]

mod package;

pub use package::{
    find_library, fmu_bytes, write_fmu, PackageError, Packed, DEFAULT_NETWORK, PLANT_LIBRARY_ENV,
    PLANT_LIBRARY_FILE,
};
