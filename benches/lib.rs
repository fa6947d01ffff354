//! Nothing to link: the benchmarks are the `[[bench]]` targets beside this
//! file, each a criterion harness over the `estim` facade.
