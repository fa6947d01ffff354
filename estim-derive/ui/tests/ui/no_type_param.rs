use estim_derive::State;

#[derive(State, Clone, Debug)]
struct Pose {
    x: f64,
    y: f64,
}

fn main() {}
