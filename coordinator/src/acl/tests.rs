//! The generated access control of small fleets: who may put and receive what.

use super::*;
use crate::fleet::Fleet;

fn fleet(batch: bool, in_plant_b: bool) -> Fleet {
    let text = format!(
        "[run]\nname = \"f\"\nduration = 1.0\ndt = 0.01\nbatch = {batch}\n\n\
         [deploy]\ncoordinator_host = \"ha\"\n[deploy.hosts]\nha = \"10.0.0.1\"\nhb = \"10.0.0.2\"\n\n\
         [references.ring]\ntype = \"circle\"\ncenter = [0.0, 0.0]\nradius = 0.5\nomega = 0.1\n{}{}",
        robot("a", "ha", "ha", false),
        robot("b", "hb", "hb", in_plant_b)
    );
    Fleet::load_str("test.toml", &text).unwrap_or_else(|e| panic!("{e}"))
}

fn robot(id: &str, plant: &str, ctl: &str, in_plant: bool) -> String {
    format!(
        "\n[[robots]]\nid = \"{id}\"\nkind = \"omni\"\ntransform = \"sat-cubic\"\nreference = \"ring\"\n\
         plant_host = \"{plant}\"\ncontroller_host = \"{ctl}\"\n{}\
         funnel_x = {{ p = 0.1, q = 0.01, mu = 0.1 }}\nv_bar = [0.07, 0.07, 0.1]\nbounds = {{ d_bar = 0.005 }}\n",
        if in_plant { "controller = \"in-plant\"\n" } else { "" }
    )
}

/// The key expressions of rule `id`.
fn keys_of(acl: &serde_json::Value, id: &str) -> Vec<String> {
    let r = acl["rules"]
        .as_array()
        .and_then(|rs| rs.iter().find(|r| r["id"] == id))
        .unwrap_or_else(|| panic!("no rule {id}"));
    r["key_exprs"]
        .as_array()
        .map(|ks| {
            ks.iter()
                .filter_map(|k| k.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn each_node_sends_and_receives_only_its_own_robots_keys() {
    let f = fleet(false, false);
    let nodes = identities(&f).unwrap();
    let cns: Vec<&str> = nodes.iter().map(|n| n.cn.as_str()).collect();
    assert_eq!(
        cns,
        [
            "plant.ha.f",
            "controller.ha.f",
            "plant.hb.f",
            "controller.hb.f"
        ]
    );
    let acl = access_control("f", &nodes, false);
    assert_eq!(
        keys_of(&acl, "plant-ha-sends"),
        [
            "ppc/f/published/plant-ha",
            "ppc/f/tap/plant-ha",
            "ppc/f/robot/a/state"
        ]
    );
    assert_eq!(keys_of(&acl, "plant-ha-receives"), ["ppc/f/robot/a/cmd"]);
    assert_eq!(
        keys_of(&acl, "controller-hb-sends"),
        [
            "ppc/f/published/controller-hb",
            "ppc/f/robot/b/cmd",
            "ppc/f/robot/b/telemetry"
        ]
    );
    assert_eq!(
        keys_of(&acl, "controller-hb-receives"),
        ["ppc/f/robot/b/state"]
    );
    assert_eq!(
        keys_of(&acl, "controller-hb-tokens"),
        ["ppc/f/alive/controller/b"]
    );
    zenoh_reads(&router_config("f", &nodes, false, "/c", 7447));
}

/// The generated text is a router config Zenoh reads.
fn zenoh_reads(text: &str) {
    let dir = std::env::temp_dir().join(format!("ppc-acl-{}-{}", std::process::id(), text.len()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("router.json5");
    std::fs::write(&p, text).unwrap();
    let r = zenoh::Config::from_file(&p);
    let _ = std::fs::remove_dir_all(&dir);
    if let Err(e) = r {
        panic!("zenoh refuses the generated router config: {e}");
    }
}

#[test]
fn in_plant_and_batch_nodes_get_their_node_keys() {
    let f = fleet(true, true);
    let nodes = identities(&f).unwrap();
    assert_eq!(nodes.len(), 3, "no controller process on hb: {nodes:?}");
    let acl = access_control("f", &nodes, true);
    assert_eq!(
        keys_of(&acl, "plant-hb-sends"),
        [
            "ppc/f/published/plant-hb",
            "ppc/f/tap/plant-hb",
            "ppc/f/batch/plant-hb/state",
            "ppc/f/batch/plant-hb/cmd/plant-hb",
            "ppc/f/batch/plant-hb/telemetry"
        ]
    );
    let rules = acl["rules"].as_array().unwrap();
    let no_rule = rules.iter().all(|r| r["id"] != "plant-hb-receives");
    assert!(
        no_rule,
        "an in-plant plant receives no command: no (empty) rule"
    );
    zenoh_reads(&router_config("f", &nodes, true, "/c", 7447));
    assert_eq!(
        keys_of(&acl, "plant-hb-tokens"),
        ["ppc/f/alive/plant/b", "ppc/f/alive/controller/b"]
    );
    assert_eq!(
        keys_of(&acl, "controller-ha-sends"),
        [
            "ppc/f/published/controller-ha",
            "ppc/f/batch/plant-ha/cmd/controller-ha",
            "ppc/f/batch/controller-ha/telemetry"
        ]
    );
    assert_eq!(
        keys_of(&acl, "controller-ha-receives"),
        ["ppc/f/batch/plant-ha/state"]
    );
    assert_eq!(
        keys_of(&acl, "plant-ha-receives"),
        ["ppc/f/batch/plant-ha/cmd/controller-ha"]
    );
}

#[test]
fn a_host_that_is_no_key_chunk_is_named() {
    let mut f = fleet(false, false);
    if let Some(d) = f.manifest.deploy.as_mut() {
        d.hosts.insert("bad.host".into(), "10.0.0.3".into());
    }
    let e = identities(&f).unwrap_err().to_string();
    assert!(e.contains("deploy.hosts.bad.host"), "{e}");
}

#[test]
fn a_plant_nodes_tap_may_carry_only_its_own_robots() {
    let s = TapScope::of(&fleet(false, false));
    let tap = "ppc/f/tap/plant-ha";
    assert!(s.allows(tap, "ppc/f/robot/a/state"));
    assert!(s.allows(tap, "ppc/f/robot/a/cmd"));
    assert!(
        !s.allows(tap, "ppc/f/robot/b/state"),
        "B's robot in A's tap"
    );
    assert!(!s.allows(tap, "ppc/f/batch/plant-hb/state"));
    assert!(s.allows(tap, "ppc/f/batch/plant-ha/cmd/controller-ha"));
    assert!(!s.allows(tap, "ppc/f/run"));
    // a node id the plan does not give (plant-<pid>): taken as it is
    assert!(s.allows("ppc/f/tap/plant-123", "ppc/f/robot/b/state"));
}
