use estim_core::Space;
use estim_derive::State;

// two mistakes, two errors; and thanks to the fallback impl, no error from
// the uses of `Pose` below
#[derive(State, Clone, Debug)]
struct Pose<T> {
    id: u32,
    #[angle]
    heading: T,
    x: f64,
}

fn needs_space<S: Space>() {}

fn main() {
    needs_space::<Pose<f64>>();
    let _ = Pose::<f64>::HEADING;
}
