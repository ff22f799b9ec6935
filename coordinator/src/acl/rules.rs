//! The router's generated access control: shared rules (declarations, run control,
//! configs, events), one `sends` / `receives` / `tokens` rule per node naming only its own
//! robots' keys, the coordinator's, monitors' and operators' rules as in the shipped
//! `deploy/security/router.json5` (scoped to the fleet), and the router config around them.

use serde_json::{json, Value};

use super::{coordinator_cn, NodeIdentity, NodeKind};

/// Every message kind (a router link relays them all).
const ALL: [&str; 9] = [
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

fn rule(id: &str, flow: &str, messages: &[&str], keys: Vec<String>) -> Value {
    let flows: Vec<&str> = match flow {
        "both" => vec!["ingress", "egress"],
        f => vec![f],
    };
    json!({ "id": id, "permission": "allow", "flows": flows, "messages": messages,
            "key_exprs": keys })
}

/// `ppc/<fleet>/<leaf>` for each leaf.
fn under(k: &str, leaves: &[&str]) -> Vec<String> {
    leaves.iter().map(|l| format!("{k}/{l}")).collect()
}

/// Rules every node, the coordinator and the observers share (ids as in router.json5).
fn shared_rules(k: &str) -> Vec<Value> {
    let answered = ["config/**", "status", "control/**"];
    vec![
        rule("router-links", "both", &ALL, under(k, &["**"])),
        rule(
            "declare-interest",
            "both",
            &["declare_subscriber", "declare_liveliness_subscriber"],
            under(k, &["**"]),
        ),
        rule(
            "tokens-see",
            "egress",
            &["liveliness_token", "reply"],
            under(k, &["alive/**"]),
        ),
        rule(
            "queryables-declare",
            "ingress",
            &["declare_queryable"],
            under(k, &answered),
        ),
        rule(
            "queryables-see",
            "egress",
            &["declare_queryable"],
            under(k, &answered),
        ),
        rule("events-send", "ingress", &["put"], under(k, &["events"])),
        rule(
            "nodes-query-config",
            "ingress",
            &["query"],
            under(k, &["config/**"]),
        ),
        rule(
            "config-replies-received",
            "egress",
            &["reply"],
            under(k, &["config/**"]),
        ),
        rule("run-received", "egress", &["put"], under(k, &["run"])),
        rule(
            "references-received",
            "egress",
            &["put"],
            under(k, &["ref/*"]),
        ),
    ]
}

/// The coordinator's, monitors' and operators' rules.
fn observer_rules(k: &str) -> Vec<Value> {
    let answered = ["config/**", "status", "control/**"];
    vec![
        rule(
            "coordinator-sends",
            "ingress",
            &["put"],
            under(k, &["run", "ref/*"]),
        ),
        rule(
            "coordinator-replies",
            "ingress",
            &["reply"],
            under(k, &answered),
        ),
        rule(
            "coordinator-token",
            "ingress",
            &["liveliness_token"],
            under(k, &["alive/coordinator/*"]),
        ),
        rule(
            "coordinator-answers",
            "egress",
            &["query"],
            under(k, &answered),
        ),
        rule(
            "query-status-and-liveliness",
            "ingress",
            &["query", "liveliness_query"],
            under(k, &["status", "alive/**"]),
        ),
        rule("observers-receive", "egress", &["put"], under(k, &["**"])),
        rule(
            "status-replies-received",
            "egress",
            &["reply"],
            under(k, &["status"]),
        ),
        rule(
            "control-requests",
            "ingress",
            &["query"],
            under(k, &["control/**"]),
        ),
        rule(
            "control-replies-received",
            "egress",
            &["reply"],
            under(k, &["control/**"]),
        ),
        rule("references-send", "ingress", &["put"], under(k, &["ref/*"])),
    ]
}

/// The plant nodes hosting any of `robots`.
fn plants_of<'a>(nodes: &'a [NodeIdentity], robots: &[String]) -> Vec<&'a NodeIdentity> {
    nodes
        .iter()
        .filter(|p| p.kind == NodeKind::Plant && p.robots.iter().any(|r| robots.contains(r)))
        .collect()
}

/// The controller nodes hosting any of `robots`.
fn controllers_of<'a>(nodes: &'a [NodeIdentity], robots: &[String]) -> Vec<&'a NodeIdentity> {
    nodes
        .iter()
        .filter(|c| c.kind == NodeKind::Controller && c.robots.iter().any(|r| robots.contains(r)))
        .collect()
}

/// What node `n` may put (ingress) and receive as puts (egress), and its tokens.
fn node_keys(k: &str, n: &NodeIdentity, nodes: &[NodeIdentity], batch: bool) -> [Vec<String>; 3] {
    let id = &n.node_id;
    let robot = |r: &String, leaf: &str| format!("{k}/robot/{r}/{leaf}");
    let (mut send, mut recv, mut tokens) = (vec![format!("{k}/published/{id}")], vec![], vec![]);
    match n.kind {
        NodeKind::Plant => {
            send.push(format!("{k}/tap/{id}"));
            let separate: Vec<String> = n
                .robots
                .iter()
                .filter(|r| !n.laws.contains(r))
                .cloned()
                .collect();
            if batch {
                send.push(format!("{k}/batch/{id}/state"));
                if !n.laws.is_empty() {
                    send.extend([
                        format!("{k}/batch/{id}/cmd/{id}"),
                        format!("{k}/batch/{id}/telemetry"),
                    ]);
                }
                let ctls = controllers_of(nodes, &separate);
                recv.extend(
                    ctls.iter()
                        .map(|c| format!("{k}/batch/{id}/cmd/{}", c.node_id)),
                );
            } else {
                send.extend(n.robots.iter().map(|r| robot(r, "state")));
                for l in &n.laws {
                    send.extend([robot(l, "cmd"), robot(l, "telemetry")]);
                }
                recv.extend(separate.iter().map(|r| robot(r, "cmd")));
            }
            tokens.extend(n.robots.iter().map(|r| format!("{k}/alive/plant/{r}")));
            tokens.extend(n.laws.iter().map(|r| format!("{k}/alive/controller/{r}")));
        }
        NodeKind::Controller => {
            if batch {
                let plants = plants_of(nodes, &n.robots);
                send.extend(
                    plants
                        .iter()
                        .map(|p| format!("{k}/batch/{}/cmd/{id}", p.node_id)),
                );
                send.push(format!("{k}/batch/{id}/telemetry"));
                recv.extend(
                    plants
                        .iter()
                        .map(|p| format!("{k}/batch/{}/state", p.node_id)),
                );
            } else {
                for r in &n.robots {
                    send.extend([robot(r, "cmd"), robot(r, "telemetry")]);
                }
                recv.extend(n.robots.iter().map(|r| robot(r, "state")));
            }
            tokens.extend(n.robots.iter().map(|r| format!("{k}/alive/controller/{r}")));
        }
    }
    [send, recv, tokens]
}

/// The `access_control` section of fleet `fleet` for `nodes` (batch keys when `batch`).
pub fn access_control(fleet: &str, nodes: &[NodeIdentity], batch: bool) -> Value {
    let k = format!("ppc/{fleet}");
    let mut rules = shared_rules(&k);
    rules.extend(observer_rules(&k));
    let common = [
        "declare-interest",
        "tokens-see",
        "queryables-see",
        "events-send",
        "nodes-query-config",
        "config-replies-received",
        "run-received",
    ];
    let mut subjects = vec![
        json!({ "id": "coordinator", "cert_common_names": [coordinator_cn(fleet)] }),
        json!({ "id": "monitors", "cert_common_names": ["monitor"] }),
        json!({ "id": "operators", "cert_common_names": ["operator"] }),
        json!({ "id": "routers", "cert_common_names": ["router"] }),
    ];
    let mut policies = vec![
        json!({ "rules": ["router-links"], "subjects": ["routers"] }),
        json!({ "rules": ["declare-interest", "tokens-see", "queryables-see"],
                "subjects": ["coordinator", "monitors", "operators"] }),
        json!({ "rules": ["coordinator-sends", "events-send", "coordinator-replies",
                          "queryables-declare", "coordinator-token", "coordinator-answers",
                          "query-status-and-liveliness", "observers-receive",
                          "control-requests", "control-replies-received"],
                "subjects": ["coordinator"] }),
        json!({ "rules": ["query-status-and-liveliness", "observers-receive",
                          "status-replies-received"], "subjects": ["monitors"] }),
        json!({ "rules": ["query-status-and-liveliness", "observers-receive",
                          "status-replies-received", "control-requests",
                          "control-replies-received", "references-send"],
                "subjects": ["operators"] }),
    ];
    for n in nodes {
        let id = &n.node_id;
        let [send, recv, tokens] = node_keys(&k, n, nodes, batch);
        subjects.push(json!({ "id": id, "cert_common_names": [n.cn] }));
        let mut own: Vec<String> = common.iter().map(|s| s.to_string()).collect();
        let mine = [
            ("sends", "ingress", "put", send),
            ("receives", "egress", "put", recv),
            ("tokens", "ingress", "liveliness_token", tokens),
        ];
        // Zenoh refuses a rule with no key (an in-plant plant receives no command)
        for (what, flow, message, keys) in mine.into_iter().filter(|m| !m.3.is_empty()) {
            rules.push(rule(&format!("{id}-{what}"), flow, &[message], keys));
            own.push(format!("{id}-{what}"));
        }
        if n.kind == NodeKind::Controller || !n.laws.is_empty() {
            own.push("references-received".into());
        }
        policies.push(json!({ "rules": own, "subjects": [id] }));
    }
    json!({ "enabled": true, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies })
}

/// The router's whole config (JSON, which JSON5 reads): QUIC with mutual TLS on `port`, its
/// certificate under `cert_dir`, and [`access_control`].
pub fn router_config(
    fleet: &str,
    nodes: &[NodeIdentity],
    batch: bool,
    cert_dir: &str,
    port: u16,
) -> String {
    let tls = json!({
        "root_ca_certificate": format!("{cert_dir}/ca.pem"),
        "listen_private_key": format!("{cert_dir}/router.key"),
        "listen_certificate": format!("{cert_dir}/router.pem"),
        "enable_mtls": true,
        "connect_private_key": format!("{cert_dir}/router.key"),
        "connect_certificate": format!("{cert_dir}/router.pem"),
        "verify_name_on_connect": true,
    });
    let config = json!({
        "mode": "router",
        "listen": { "endpoints": [format!("quic/0.0.0.0:{port}")] },
        "scouting": { "multicast": { "enabled": false }, "gossip": { "enabled": false } },
        "transport": { "link": { "tls": tls } },
        "access_control": access_control(fleet, nodes, batch),
    });
    let body = serde_json::to_string_pretty(&config).unwrap_or_default();
    format!(
        "// The router of fleet {fleet} with least-privilege access control per node, written by\n\
         // `coordinator plan --acl-out` from the manifest's [deploy]: each plant-sim (CN\n\
         // plant.<host>.{fleet}) may put only its own robots' states (or its batch/<node>/state),\n\
         // its tap/<node> and published/<node>, and events; each controller\n\
         // (controller.<host>.{fleet}) only its robots' commands and telemetry (or its batch\n\
         // keys); each receives only its robots' keys. Default deny. See\n\
         // docs/reliability-security.md.\n{body}\n"
    )
}
