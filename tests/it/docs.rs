//! The reference documentation against the code it documents.

use rendezvous::metrics::RunMetrics;
use std::path::Path;

/// Every metric a run reports has its row in docs/reference/metrics.md
/// (`| \`name\` | unit | kind | definition | defined when |`) with the
/// unit and kind (count or real) its model declares, and the document
/// lists no metric the code lacks.
#[test]
fn every_metric_is_documented_with_its_unit_and_kind() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("docs/reference/metrics.md")).unwrap();
    let rows: Vec<Vec<&str>> = text
        .lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| {
            l.split(" | ")
                .map(|c| c.trim_matches(|c| c == '|' || c == ' '))
                .collect()
        })
        .collect();
    let documented: Vec<&str> = rows.iter().map(|r| r[0].trim_matches('`')).collect();
    for (i, name) in RunMetrics::NAMES.iter().enumerate() {
        let row = rows
            .iter()
            .find(|r| r[0] == format!("`{name}`"))
            .unwrap_or_else(|| panic!("metrics.md has no row for `{name}`"));
        assert_eq!(row[1], RunMetrics::UNITS[i], "unit of `{name}`");
        let kind = if RunMetrics::REAL[i] { "real" } else { "count" };
        assert_eq!(row[2], kind, "kind of `{name}`");
    }
    for name in documented {
        assert!(
            name == "success" || RunMetrics::NAMES.contains(&name),
            "metrics.md documents `{name}`, which no run reports"
        );
    }
}
