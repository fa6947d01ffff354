use estim_derive::State;
use nalgebra::SVector;

#[derive(State, Clone, Debug)]
struct Track<T, const N: usize> {
    p: SVector<T, N>,
}

fn main() {}
