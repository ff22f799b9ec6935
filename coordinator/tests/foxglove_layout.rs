//! The shipped Foxglove layout (`deploy/foxglove/ppc-run.json`) plots fields that exist: every
//! message path names a channel the recorder writes for the demo fleet and a field of that
//! channel's JSON schema, for a robot of `deploy/fleets/demo.toml`.

use std::path::Path;

use coordinator::record::schema::Kind;

#[test]
fn every_plotted_path_is_a_recorded_channel_and_a_field_of_its_schema() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let layout: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("deploy/foxglove/ppc-run.json")).unwrap(),
    )
    .expect("the layout is JSON");
    let fleet = coordinator::fleet::Fleet::load_file(&root.join("deploy/fleets/demo.toml"))
        .expect("the demo fleet loads");
    let mut checked = 0;
    for (id, panel) in layout["configById"].as_object().unwrap() {
        let mut paths: Vec<String> = panel["paths"]
            .as_array()
            .map(|p| {
                p.iter()
                    .filter_map(|x| x["value"].as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default();
        if let Some(t) = panel["topicPath"].as_str() {
            paths.push(t.to_string());
        }
        assert!(!paths.is_empty(), "{id}: no message path");
        for p in paths {
            // "topic".field[index](.@modifier)
            let (topic, rest) = p
                .strip_prefix('"')
                .and_then(|s| s.split_once('"'))
                .unwrap_or_else(|| panic!("{id}: {p}: topic not quoted"));
            let kind = Kind::of_key(fleet.name(), topic)
                .unwrap_or_else(|| panic!("{id}: {topic} is not a channel the recorder writes"));
            if let Some(robot) = protocol::keys::parse(fleet.name(), topic).and_then(|k| k.robot())
            {
                assert!(
                    fleet.robots.iter().any(|r| r.id == robot),
                    "{id}: no robot {robot} in the demo fleet"
                );
            }
            if let Some(field) = rest.strip_prefix('.') {
                let name = field.split(['[', '.']).next().unwrap();
                assert!(
                    kind.json_schema()["properties"][name].is_object(),
                    "{id}: {kind:?} has no field {name}"
                );
            }
            checked += 1;
        }
    }
    assert!(checked >= 10, "{checked} paths checked");
}
