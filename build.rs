//! Build script: the stock station files built into the binary (so that an installed armlab
//! can write out a station folder, `armlab init`, and run from anywhere), and the rpath of the
//! `realsense` feature, whose library lives in third_party/.

use std::path::{Path, PathBuf};

/// Every file under `dir`, sorted, relative to `base`.
fn files(base: &Path, dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<_> = entries.flatten().map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            files(base, &p, out);
        } else if let Ok(rel) = p.strip_prefix(base) {
            out.push(rel.to_path_buf());
        }
    }
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut list = Vec::new();
    for dir in ["config", "scripts"] {
        files(root, &root.join(dir), &mut list);
        println!("cargo:rerun-if-changed={dir}");
    }
    let mut code = String::from(
        "/// The stock station files: (path in the station folder, contents).\npub const FILES: &[(&str, &[u8])] = &[\n",
    );
    for rel in &list {
        let rel = rel.to_string_lossy().replace('\\', "/");
        code.push_str(&format!(
            "    ({rel:?}, include_bytes!({:?})),\n",
            root.join(&rel).display().to_string()
        ));
    }
    code.push_str("];\n");
    let out =
        PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("stock_files.rs");
    std::fs::write(&out, code).expect("OUT_DIR is writable");

    // realsense-sys's pkg-config rpath (a rustc-link-arg from a dependency) is dropped by cargo;
    // set it here so binaries and test binaries find third_party/realsense/lib at run time.
    if std::env::var_os("CARGO_FEATURE_REALSENSE").is_some() {
        let dir = root.join("third_party/realsense/lib");
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
    }
    println!("cargo:rerun-if-changed=build.rs");
}
