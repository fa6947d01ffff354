use estim_derive::State;

#[derive(State, Clone, Debug)]
struct Pose<T, U> {
    x: T,
    y: U,
}

fn main() {}
