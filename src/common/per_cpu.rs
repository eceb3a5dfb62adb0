//! The hot path built per CPU level: a function wrapped in [`built_per_cpu!`] is compiled for the
//! baseline x86-64 and for x86-64-v3 (AVX2, FMA, BMI1/2, LZCNT), and its first call picks the
//! build the CPU can run (the `multiversion` crate; an atomic pointer keeps the choice, read
//! without a lock). Rust contracts no `a * b + c` into an FMA unless the code asks, so the two
//! builds round alike and give the same results to the bit; on other architectures only the
//! baseline build exists. Why not `-C target-cpu` for the crate: such a binary would not start on
//! a machine-side PC without AVX2 (docs/performance.md, "The hot path built for AVX2 as well").

/// Wraps one free function (not a method: `multiversion` takes no `self`), whose body should be
/// an `#[inline(always)]` call so that both builds hold the whole computation.
macro_rules! built_per_cpu {
    ($function:item) => {
        #[multiversion::multiversion(targets("x86_64+avx2+fma+bmi1+bmi2+lzcnt"))]
        $function
    };
}
pub(crate) use built_per_cpu;
