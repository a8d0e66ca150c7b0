//! docs/paper.md's tables are made from docs/paper-summary.json (the
//! `summary.json` of `swarmflow paper --seeds 20`), never by hand: this
//! test fails when they differ. To make them again after a new run:
//!
//! ```text
//! swarmflow paper --out paper-20 --seeds 20
//! cp paper-20/summary.json docs/paper-summary.json
//! SWARMFLOW_BLESS=1 cargo test -p swarmflow-paper --test docs
//! ```

use std::path::Path;

#[test]
fn docs_paper_md_is_made_from_its_summary() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let doc_path = root.join("docs/paper.md");
    let doc = std::fs::read_to_string(&doc_path).expect("docs/paper.md");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("docs/paper-summary.json")).expect("docs/paper-summary.json"))
            .expect("docs/paper-summary.json is JSON");
    // The summary is of a run over seeds, with its comparisons.
    assert!(
        summary["comparisons"].as_array().is_some_and(|c| !c.is_empty()),
        "docs/paper-summary.json is not of `paper --seeds N`"
    );
    let made = swarmflow_paper::regenerate_docs(&doc, &summary).expect("docs/paper.md has its generated section");
    if std::env::var_os("SWARMFLOW_BLESS").is_some() {
        std::fs::write(&doc_path, &made).expect("write docs/paper.md");
        return;
    }
    assert!(
        doc == made,
        "docs/paper.md differs from what docs/paper-summary.json makes; run SWARMFLOW_BLESS=1 cargo test -p swarmflow-paper --test docs"
    );
}

#[test]
fn the_generated_section_is_replaced_whole() {
    let summary = serde_json::json!({
        "headline": "over 2 seeds, 1 of 1 claims that start at random hold on every seed",
        "figures": [{"figure": "10", "claim": "no collision", "holds": true, "held": 2, "seeds": 2,
                     "holds_interval": [0.34, 1.0], "holds_builtin": true, "metrics": {}, "files": []}],
        "comparisons": [],
    });
    let doc = format!(
        "intro\n{}\nstale\n{}\noutro\n",
        swarmflow_paper::DOCS_BEGIN,
        swarmflow_paper::DOCS_END
    );
    let made = swarmflow_paper::regenerate_docs(&doc, &summary).unwrap();
    assert!(made.starts_with("intro\n") && made.ends_with("\noutro\n"), "{made}");
    assert!(!made.contains("stale"));
    assert!(
        made.contains("| 10 | no collision | yes, on every seed (2 of 2, 95% [0.34, 1.00]); the built-in starts: yes |"),
        "{made}"
    );
    assert!(made.contains("Over 2 seeds"));
    // Made again from what it made: the same text.
    assert_eq!(swarmflow_paper::regenerate_docs(&made, &summary).unwrap(), made);
    assert!(swarmflow_paper::regenerate_docs("no section", &summary).is_none());
}
