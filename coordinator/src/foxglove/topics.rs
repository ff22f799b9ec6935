//! The 3D view's own topics, under `ppc/<fleet>/viz/…`: not fleet keys
//! ([`protocol::keys::parse`] refuses them), so whatever republishes a recording's fleet
//! channels (replay) leaves them out. The ppc messages keep their fleet keys as topics.

/// Robot `robot`'s frames (`foxglove.FrameTransforms`).
pub fn tf(fleet: &str, robot: &str) -> String {
    format!("ppc/{fleet}/viz/tf/{robot}")
}

/// The fleet's drawing: links, chassis, paths (`foxglove.SceneUpdate`).
pub fn scene(fleet: &str) -> String {
    format!("ppc/{fleet}/viz/scene")
}

/// The run's events as log lines (`foxglove.Log`).
pub fn log(fleet: &str) -> String {
    format!("ppc/{fleet}/viz/log")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_viz_topics_are_not_fleet_keys() {
        for t in [tf("f", "arm-0"), scene("f"), log("f")] {
            assert!(t.starts_with("ppc/f/viz/"), "{t}");
            assert_eq!(protocol::keys::parse("f", &t), None, "{t}");
        }
    }
}
