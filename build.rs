//! Build script: the stock station files built into the binary (so that an installed armlab
//! can write out a station folder, `armlab init`, and run from anywhere), and the rpath of the
//! `realsense` feature, whose library lives in third_party/, and the git commit the binary is
//! built from (with a dirty flag), which every result armlab writes is stamped with.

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
    // Read when the script runs, not when it was compiled (`env!`): a checkout moved to another
    // folder keeps its compiled build script, which would otherwise look in the old folder and
    // find no stock files at all.
    let root =
        PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let root = root.as_path();
    let mut list = Vec::new();
    for dir in ["config", "scripts"] {
        files(root, &root.join(dir), &mut list);
        println!("cargo:rerun-if-changed={dir}");
    }
    assert!(
        list.iter().any(|p| p.starts_with("config"))
            && list.iter().any(|p| p.starts_with("scripts")),
        "no stock files under {}: config/ and scripts/ belong beside Cargo.toml",
        root.display()
    );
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
    git_stamp(root);
    println!("cargo:rerun-if-changed=build.rs");
}

/// `ARMLAB_GIT_COMMIT` (the commit hash, or "unknown" outside a git checkout or without git)
/// and `ARMLAB_GIT_DIRTY` ("true" when tracked files differ from that commit, "unknown" when
/// it cannot be told) for `provenance.rs`.
fn git_stamp(root: &Path) {
    let git = |args: &[&str]| -> Option<String> {
        let out = std::process::Command::new("git")
            // Never write the index (a plain `git status` refreshes it, which would make cargo
            // rerun this script on every build).
            .arg("--no-optional-locks")
            .args(args)
            .current_dir(root)
            .output()
            .ok()?;
        out.status
            .success()
            .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
    };
    let commit = git(&["rev-parse", "HEAD"]).filter(|c| c.len() >= 7);
    let dirty = match &commit {
        Some(_) => match git(&["status", "--porcelain", "--untracked-files=no"]) {
            Some(s) => (!s.is_empty()).to_string(),
            None => "unknown".into(),
        },
        None => "unknown".into(),
    };
    println!(
        "cargo:rustc-env=ARMLAB_GIT_COMMIT={}",
        commit.as_deref().unwrap_or("unknown")
    );
    println!("cargo:rustc-env=ARMLAB_GIT_DIRTY={dirty}");
    let built = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    println!("cargo:rustc-env=ARMLAB_BUILD_ID={built}");
    // A new commit moves the branch's ref and rewrites the index; an edit shows in src/.
    if let Some(git_dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        let g = Path::new(&git_dir);
        for f in ["HEAD", "index", "packed-refs"] {
            println!("cargo:rerun-if-changed={}", g.join(f).display());
        }
        if let Some(head) = git(&["symbolic-ref", "-q", "HEAD"]) {
            println!("cargo:rerun-if-changed={}", g.join(head).display());
        }
    }
    for dir in ["src", "Cargo.toml", "Cargo.lock"] {
        println!("cargo:rerun-if-changed={dir}");
    }
}
