use estim_derive::State;

#[derive(State, Clone, Debug)]
#[angle]
struct Bearing<T> {
    theta: T,
}

fn main() {}
