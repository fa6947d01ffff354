//! Where the framework lives as seen from the crate using the derive.
//!
//! A model crate depends on `estim-core`; an application may depend only on
//! the `estim` facade, which re-exports all of estim-core (and `nalgebra`).
//! The generated code names whichever the calling crate has, found in its
//! `Cargo.toml`, so both compile.

use proc_macro_crate::{FoundCrate, crate_name};
use proc_macro2::{Ident, Span, TokenStream};
use quote::quote;

/// `::estim_core`, `::estim`, or the name the caller renamed either to.
pub fn root() -> TokenStream {
    let found = |package: &str| match crate_name(package) {
        // `Itself` happens in the package's own tests and examples, which
        // reach the library by its crate name
        Ok(FoundCrate::Itself) => Some(package.replace('-', "_")),
        Ok(FoundCrate::Name(name)) => Some(name),
        Err(_) => None,
    };
    let name = found("estim-core").or_else(|| found("estim")).unwrap_or_else(|| "estim_core".to_string());
    let ident = Ident::new(&name, Span::call_site());
    quote!(::#ident)
}
