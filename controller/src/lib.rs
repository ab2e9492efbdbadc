//! Controllers for the district heating network: the building NMPC, DecMPC
//! and DMPC/ADMM (SPEC §3). Not yet implemented: see the issue tracker.
#![forbid(unsafe_code)]
