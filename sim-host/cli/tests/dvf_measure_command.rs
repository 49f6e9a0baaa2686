//! `microvalue dvf measure` end to end on a tiny model: the table, the figure and one CSV
//! row per sampler, N and probe with the rollout values beside the model's.
use std::path::Path;
use std::process::Command;

fn microvalue(args: &[&str], dir: &Path) {
    let out = Command::new(env!("CARGO_BIN_EXE_microvalue"))
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "microvalue {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn measure_writes_every_probes_values_beside_the_table() {
    let dir = std::env::temp_dir().join(format!("microvalue-measure-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let collect = "collect --scenario reach --policy noisy --episodes 20 --seed 1 --out d.mv";
    let train = "train dvf --data d.mv --out ck --steps 20 --hidden 8 --quiet";
    let measure = "dvf measure --checkpoint ck --data d.mv --states 2 --actions 2 --rollouts 4 \
                   --samples 2,3 --repeats 1 --out o";
    for command in [collect, train, measure] {
        microvalue(&command.split_whitespace().collect::<Vec<_>>(), &dir);
    }
    assert!(dir.join("o/dvf-measure.md").is_file());
    assert!(dir.join("o/dvf-futures.png").is_file());
    let csv = std::fs::read_to_string(dir.join("o/dvf-probe-values.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 10);
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // 5 samplers (K = 1, 2, 4, 8, ancestral) and the exact occupancy drawn two ways x 2
    // sample counts x 4 probes.
    assert_eq!(rows.len(), 7 * 2 * 4, "{csv}");
    assert!(rows[5 * 2 * 4..6 * 2 * 4]
        .iter()
        .all(|row| row[0] == "exact (independent)"));
    assert!(rows[6 * 2 * 4..]
        .iter()
        .all(|row| row[0] == "exact (Latin hypercube)"));
    for row in &rows {
        assert_eq!(row.len(), header.len(), "{row:?}");
        let number = |column: &str| -> f64 {
            let at = header.iter().position(|h| *h == column).unwrap();
            row[at].parse().unwrap()
        };
        assert!(number("distance_to_goal_m") >= 0.0, "{row:?}");
        // Dense values are minus discounted distances; sparse ones lie in [-1 / (1 - gamma), 0].
        assert!(number("rollout_dense") <= 0.0 && number("model_dense") <= 0.0);
        for sparse in ["rollout_sparse", "model_sparse"] {
            assert!((-20.0 - 1e-3..=0.0).contains(&number(sparse)), "{row:?}");
        }
    }
    // A probe's rollout values do not depend on the sampler.
    let truth = |block: &[Vec<&str>]| -> Vec<String> {
        block
            .iter()
            .map(|row| format!("{} {} {}", row[2], row[6], row[8]))
            .collect()
    };
    for block in rows.chunks(4) {
        assert_eq!(truth(block), truth(&rows[..4]));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
