use estim_derive::State;

#[derive(State, Clone, Debug)]
enum Mode<T> {
    Still,
    Moving(T),
}

fn main() {}
