use estim_derive::State;

#[derive(State, Clone, Debug)]
struct Pose<'a, T> {
    x: T,
    name: &'a T,
}

fn main() {}
