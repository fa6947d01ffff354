//! Review probes for UdEkf (placeholder while building).
#[test]
fn placeholder() {}
