//! Routing benchmark. SKELETON: the routing helper fills it in.
fn main() {}
