use estim_derive::State;

#[derive(State, Clone, Debug)]
struct Nothing;

fn main() {}
