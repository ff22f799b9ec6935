//! Declarations both node binaries make the same way: the loop's publishers (states and
//! commands, per robot or batched) and the hosted robots' liveliness tokens.

use zenoh::bytes::Encoding;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::PublisherBuilder;
use zenoh::qos::Priority;
use zenoh::Session;

use crate::node::loop_congestion;

/// A publisher of the control loop on `key` (a state, a command, or their batches): express,
/// real-time priority, and the loop's congestion control for `mode`
/// ([`loop_congestion`]). Declare it with `.await` or `.wait()`.
pub fn loop_publisher(
    session: &Session,
    key: String,
    encoding: Encoding,
    mode: protocol::Mode,
) -> PublisherBuilder<'_, 'static> {
    session
        .declare_publisher(key)
        .encoding(encoding)
        .congestion_control(loop_congestion(mode))
        .priority(Priority::RealTime)
        .express(true)
}

/// The liveliness token on `key` (`FleetKeys::alive`), held as long as the robot is hosted.
pub async fn liveliness_token(session: &Session, key: String) -> zenoh::Result<LivelinessToken> {
    session.liveliness().declare_token(key).await
}
