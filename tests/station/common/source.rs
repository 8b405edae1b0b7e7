//! The crate's own source, for the tests that hold it to a rule (sizes, typed errors): every
//! Rust file of src/ with its path from the crate's root and its code up to its unit tests
//! (`#[cfg(test)] mod tests`, which may do what the code may not).

use std::path::{Path, PathBuf};

/// A file of src/: its path from the crate's root (`src/a/b.rs`) and its code without its
/// unit tests.
pub struct SourceFile {
    /// `src/…`, with `/` between the parts.
    pub path: String,
    /// The code up to `#[cfg(test)] mod tests`.
    pub code: String,
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Every Rust file of src/, in path order.
pub fn src_files() -> Vec<SourceFile> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    files.sort();
    files
        .iter()
        .map(|f| {
            let mut code = std::fs::read_to_string(f).unwrap();
            if let Some(at) = code.find("#[cfg(test)]\nmod tests") {
                code.truncate(at);
            }
            let path = f
                .strip_prefix(root)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            SourceFile { path, code }
        })
        .collect()
}
