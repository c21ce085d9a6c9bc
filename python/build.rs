//! Links a Rust test binary against the configured libpython, not Debian's system one
//! (../shared/recipes/python-bindings).
fn main() {
    pyo3_build_config::add_libpython_rpath_link_args();
}
