//! The checked-in header is what cbindgen generates from the source now.
//! `MICROVALUE_BLESS=1 cargo test -p microvalue-capi --test header` rewrites it.

#[test]
fn checked_in_header_is_up_to_date() {
    let crate_dir = env!("CARGO_MANIFEST_DIR");
    let config = cbindgen::Config::from_file(format!("{crate_dir}/cbindgen.toml"))
        .expect("cbindgen.toml parses");
    let bindings = cbindgen::Builder::new()
        .with_crate(crate_dir)
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header");
    let mut generated = Vec::new();
    bindings.write(&mut generated);
    let generated = String::from_utf8(generated).expect("the header is UTF-8");
    let path = format!("{crate_dir}/include/microvalue.h");
    if std::env::var_os("MICROVALUE_BLESS").is_some() {
        std::fs::write(&path, &generated).expect("the header is writable");
    }
    let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        checked_in == generated,
        "{path} is stale: run MICROVALUE_BLESS=1 cargo test -p microvalue-capi --test header"
    );
}
