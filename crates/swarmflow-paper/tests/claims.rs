//! The paper's claims, checked without the binary: which hold on the
//! built-in scenarios (docs/paper.md says why Fig. 2's does not), and the
//! analytic rows to round-off.

use swarmflow_paper::{Headless, reproduce, summary_json, summary_markdown};

#[test]
fn the_claims_of_the_paper() {
    let rows = reproduce(&mut Headless).unwrap();
    let figures: Vec<&str> = rows.iter().map(|r| r.figure).collect();
    assert_eq!(figures, ["1", "2", "3", "4", "7", "8", "9", "10", "11", "moving"]);
    for r in &rows {
        assert!(r.holds, "Fig. {}: {}", r.figure, r.claim);
        assert!(r.files.is_empty());
    }
    // Figs. 1 and 4 are analytic: eq. 9's points to round-off.
    let e1 = rows[0].metrics["uniform"]["max_error"].as_f64().unwrap();
    assert!(e1 < 1e-9, "{e1}");
    for c in ["C=1", "C=2", "C=3"] {
        let e = rows[3].metrics[c]["max_error"].as_f64().unwrap();
        assert!(e < 1e-9, "{c}: {e}");
    }
    // Fig. 2 holds with thresholding as the paper means it (no band
    // reaching another circle); the fixed influence 3, whose bands
    // overlap, lets one of the 25 robots touch a body; the exact method
    // none, on the same releases.
    let fixed = &rows[1].metrics["comparison_fixed_influence"];
    assert_eq!(fixed["collisions"]["agent_obstacle"], 1);
    let exact = &rows[1].metrics["comparison_exact_method"];
    assert_eq!(exact["collisions"]["agent_obstacle"], 0);
    // Moving obstacles: the comparison without the exact flow and the
    // repellents does touch them (with solid bodies: put back on the
    // surface, clearance 0).
    let moving = &rows[9].metrics;
    assert_eq!(moving["collisions"]["agent_obstacle"], 0);
    assert!(moving["min_clearance"].as_f64().unwrap() > 0.0);
    let plain = &moving["comparison_superposed_without_repellents"];
    assert!(plain["agent_obstacle"].as_u64().unwrap() > 0, "{plain}");
    assert_eq!(plain["min_clearance"], 0.0);
    // The tables say the same.
    let json = summary_json(&rows, &[]);
    assert_eq!(json["figures"].as_array().unwrap().len(), 10);
    let md = summary_markdown(&rows, &[]);
    assert_eq!(md.matches("| yes |").count(), 10);
    assert_eq!(md.matches("| **no** |").count(), 0);
}
