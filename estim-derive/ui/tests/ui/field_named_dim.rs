use estim_derive::State;

#[derive(State, Clone, Debug)]
struct Boxed<T> {
    dim: T,
    width: T,
}

fn main() {}
