//! Tests of the one resolve pass: typed configs, their wire shape, located issues, and
//! references parsed as the path types.

use super::*;
use crate::codec::WireMessage;

const DEMO: &str = include_str!("../../../../deploy/fleets/demo.toml");
const COMPARE: &str = include_str!("../../../../deploy/fleets/compare-scara-nominal.toml");

fn configs(text: &str) -> Result<Vec<RobotConfig>, Vec<ManifestIssue>> {
    fleet(&Manifest::from_toml(text).unwrap())
}

#[test]
fn configs_keep_the_flat_wire_shape_and_round_trip() {
    for text in [DEMO, COMPARE] {
        for cfg in configs(text).unwrap() {
            let json: serde_json::Value = serde_json::from_slice(&cfg.encode()).unwrap();
            for key in [
                "id",
                "kind",
                "run",
                "law",
                "transform",
                "funnel_x",
                "bounds",
            ] {
                assert!(json.get(key).is_some(), "{key} in {json}");
            }
            assert!(json["transform"].is_string());
            assert_eq!(json["funnel_v"].is_null(), cfg.law.funnel_v().is_none());
            let back: RobotConfig = serde_json::from_value(json).unwrap();
            assert_eq!(back, cfg);
        }
    }
}

#[test]
fn baseline_tables_become_their_law() {
    let cfgs = configs(COMPARE).unwrap();
    let by_id = |id: &str| cfgs.iter().find(|c| c.id == id).unwrap();
    let LawSpec::Classic(c) = &by_id("ppc-classic").law else {
        panic!("classic law expected")
    };
    assert_eq!(c.k_x, vec![2.0; 2]);
    assert_eq!(c.velocity_stage.as_ref().unwrap().k_v, vec![3.0; 2]);
    assert!(matches!(by_id("pid").law, LawSpec::Pid(_)));
}

#[test]
fn a_flat_config_with_one_gain_for_every_axis_still_decodes() {
    let cfg = configs(COMPARE)
        .unwrap()
        .into_iter()
        .find(|c| c.id == "pid")
        .unwrap();
    let mut json: serde_json::Value = serde_json::from_slice(&cfg.encode()).unwrap();
    json["pid"]["kp"] = serde_json::json!(60.0);
    let back: RobotConfig = serde_json::from_value(json.clone()).unwrap();
    assert_eq!(back, cfg);
    json["pid"] = serde_json::Value::Null;
    assert!(serde_json::from_value::<RobotConfig>(json).is_err());
}

#[test]
fn a_dimension_mismatch_is_an_issue_at_its_field_not_a_nan() {
    let bad = DEMO.replacen("v_bar = 6.0", "v_bar = [6.0, 6.0, 6.0]", 1);
    let issues = configs(&bad).unwrap_err();
    assert_eq!(issues.len(), 1, "{issues:?}");
    assert_eq!(issues[0].path, "robots[0] (scara-1).v_bar");
    assert!(issues[0].message.contains("give one, or 2"), "{issues:?}");
}

#[test]
fn an_unknown_transform_is_located() {
    let bad = DEMO.replacen("transform = \"tanh\"", "transform = \"tanh:x\"", 1);
    let issues = configs(&bad).unwrap_err();
    assert_eq!(issues[0].path, "robots[1] (scara-2).transform");
    assert!(
        issues[0].message.contains("unknown transform"),
        "{issues:?}"
    );
}

fn parse(reference: &str) -> Result<Manifest, String> {
    Manifest::from_toml(&format!(
        "[run]\nname = \"x\"\nduration = 1.0\ndt = 0.01\n[references.r]\n{reference}\n"
    ))
}

#[test]
fn references_are_the_path_types() {
    let m = parse("type = \"circle\"\ncenter = [1.0, 0.0]\nradius = 0.3\nomega = 0.5").unwrap();
    assert!(matches!(
        m.references["r"],
        ReferenceDef::Task(crate::TaskPath::Circle { radius, .. }) if radius == 0.3
    ));
    let m = parse("type = \"joint-sinusoid\"\noffset = [0.0]\namplitude = [1.0]\nomega = [1.0]")
        .unwrap();
    assert!(matches!(&m.references["r"], ReferenceDef::JointSinusoid(j) if j.offset == [0.0]));
    let m = parse("type = \"streamed\"\ndim = 2").unwrap();
    assert!(matches!(
        m.references["r"],
        ReferenceDef::Streamed { dim: 2, .. }
    ));
}

#[test]
fn reference_typos_are_refused_by_name() {
    let e = parse("type = \"circle\"\ncenter = [1.0, 0.0]\nradus = 0.3\nomega = 0.5").unwrap_err();
    eprintln!("{e}");
    let e2 = parse("type = \"spiral\"\ncenter = [1.0, 0.0]").unwrap_err();
    eprintln!("{e2}");
    let e3 = parse(
        "type = \"joint-sinusoid\"\noffset = [0.0]\namplitude = [1.0]\nomega = [1.0]\nfoo = 1",
    )
    .unwrap_err();
    eprintln!("{e3}");
    let e4 = parse("type = \"streamed\"\ndim = 2\nfoo = 1").unwrap_err();
    eprintln!("{e4}");
    assert!(e.contains("radus"), "{e}");
    assert!(e2.contains("spiral"), "{e2}");
    assert!(e3.contains("foo"), "{e3}");
    assert!(e4.contains("foo"), "{e4}");
}
