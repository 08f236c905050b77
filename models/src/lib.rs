//! The benchmark robots' `.ocp` files (in `models/`), compiled at build time by
//! `ocp_codegen::Builder` (see `build.rs`) into one module per model.

include!(concat!(env!("OUT_DIR"), "/ocp_models.rs"));
