//! Fingerprints the code-generation pipeline (the sources of `ocp-cas`, `ocp-dsl` and this crate)
//! for the cache keys of generated files: a change anywhere in the derivation must regenerate,
//! not only a change of the emitter. Outside this workspace (a published crate) the sibling
//! folders are absent and the crate versions stand in for them.

use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs" || x == "pest" || x == "wgsl") {
            out.push(p);
        }
    }
}

fn main() {
    let root = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    eat(env!("CARGO_PKG_VERSION").as_bytes());
    for dir in [root.join("src"), root.join("../cas/src"), root.join("../dsl/src")] {
        println!("cargo:rerun-if-changed={}", dir.display());
        let mut list = Vec::new();
        files(&dir, &mut list);
        list.sort();
        for f in list {
            eat(f.strip_prefix(&root).unwrap_or(&f).to_string_lossy().as_bytes());
            eat(&std::fs::read(&f).unwrap_or_default());
        }
    }
    println!("cargo:rustc-env=OCP_PIPELINE_FINGERPRINT={h:016x}");
}
