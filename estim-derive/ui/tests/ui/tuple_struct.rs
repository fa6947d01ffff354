use estim_derive::State;

#[derive(State, Clone, Debug)]
struct Pose<T>(T, T);

fn main() {}
