//! The golden vectors `microvalue export` writes beside a blob: the host runtime
//! reproduces them exactly from the blob file, for WVF and DVF blobs in every mode,
//! and a vector file is refused for another blob.
use microvalue_export::samples::{dataset, dvf_source, wvf_source};
use microvalue_export::source::Source;
use microvalue_export::vectors::{vectors_path, GoldenVectors};
use microvalue_export::{export, ExportOptions, Mode};
use microvalue_runtime::Model;

#[test]
fn exported_golden_vectors_match_the_runtime_on_the_written_blob() {
    let dir = std::env::temp_dir().join(format!("microvalue-golden-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let data = dataset(10);
    for (name, source) in [
        ("wvf", Source::Wvf(wvf_source(true))),
        ("dvf", Source::Dvf(dvf_source())),
    ] {
        for mode in [Mode::F32, Mode::W8, Mode::W8A8] {
            let options = ExportOptions {
                mode,
                goals: 4,
                probes: 100,
                sampler_steps: 2,
                agreement_states: 0,
                ..ExportOptions::default()
            };
            let exported = export(&source, Some(&data), &options).unwrap();
            let path = dir.join(format!("{name}-{}.mvb", mode.name()));
            std::fs::write(&path, &exported.blob).unwrap();
            std::fs::write(vectors_path(&path), exported.golden.to_json()).unwrap();

            let blob = std::fs::read(&path).unwrap();
            let vectors = GoldenVectors::read(&vectors_path(&path)).unwrap();
            let model = Model::from_bytes(&blob).unwrap();
            assert_eq!(vectors.networks.len(), model.networks().count());
            assert!(vectors.networks.iter().all(|n| !n.cases.is_empty()));
            // Same kernels, same blob, same host: bit for bit.
            assert_eq!(
                vectors.check(&blob, &model).unwrap(),
                0.0,
                "{name} {mode:?}"
            );
        }
    }
    let wvf = GoldenVectors::read(&dir.join("wvf-w8.mvb.golden.json")).unwrap();
    let dvf_blob = std::fs::read(dir.join("dvf-w8.mvb")).unwrap();
    let dvf = Model::from_bytes(&dvf_blob).unwrap();
    assert!(
        wvf.check(&dvf_blob, &dvf).is_err(),
        "vectors of another blob are refused"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
