//! Build script: only for the `realsense` feature, whose library lives in third_party/.

fn main() {
    // realsense-sys's pkg-config rpath (a rustc-link-arg from a dependency) is dropped by cargo;
    // set it here so binaries and test binaries find third_party/realsense/lib at run time.
    if std::env::var_os("CARGO_FEATURE_REALSENSE").is_some() {
        let dir =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("third_party/realsense/lib");
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
    }
    println!("cargo:rerun-if-changed=build.rs");
}
