//! Code generation: the `Space` impl, the named tangent and the inherent
//! index constants.

use crate::ast::{Field, Input, Kind};
use proc_macro2::{Span, TokenStream};
use quote::{format_ident, quote, quote_spanned};
use std::collections::BTreeSet;
use syn::ext::IdentExt;
use syn::spanned::Spanned;
use syn::{DeriveInput, Ident};

/// The whole expansion of `#[derive(State)]`: the generated items, or the
/// errors followed by a fallback impl that keeps the rest of the crate from
/// reporting the struct as not being a `Space`.
pub fn derive(node: &DeriveInput) -> TokenStream {
    let mut errors = Vec::new();
    let input = Input::from_syn(node, &mut errors);
    input.validate(&mut errors);
    let mut errors = errors.into_iter();
    match errors.next() {
        None => expand(&input),
        Some(mut first) => {
            for e in errors {
                first.combine(e);
            }
            let errors = first.to_compile_error();
            let fallback = if input.wants_fallback() { fallback(&input) } else { TokenStream::new() };
            quote! { #errors #fallback }
        }
    }
}

/// Local variable names of the generated methods; mixed-site hygiene keeps
/// them apart from anything the user's crate defines.
struct Locals {
    d: Ident,
    other: Ident,
    out: Ident,
    v: Ident,
    n: Ident,
    first: Ident,
}

impl Locals {
    fn new() -> Self {
        let ident = |name| Ident::new(name, Span::mixed_site());
        Locals {
            d: ident("d"),
            other: ident("other"),
            out: ident("out"),
            v: ident("v"),
            n: ident("n"),
            first: ident("first"),
        }
    }
}

/// Where each field sits in the tangent, as const expressions that do not
/// mention the scalar parameter (stable Rust forbids that in const generic
/// arguments such as `Const<{ .. }>` and `fixed_rows::<{ .. }>`). They read
/// the inherent range constants of the `f64` member, so each field's DOF is
/// written in one place only.
struct Layout {
    /// The first tangent index of each field.
    starts: Vec<TokenStream>,
    /// The DOF of each field.
    dims: Vec<TokenStream>,
    /// The tangent dimension.
    total: TokenStream,
}

impl Layout {
    fn new(input: &Input, fields: &[Field]) -> Self {
        let ident = input.ident;
        let this = quote!(<#ident<::core::primitive::f64>>);
        let starts = fields
            .iter()
            .map(|f| {
                let c = f.const_ident();
                quote!(#this::#c.start)
            })
            .collect();
        let dims = fields
            .iter()
            .map(|f| {
                if f.kind.is_inline() {
                    quote!(1usize)
                } else {
                    let c = f.const_ident();
                    quote!(#this::#c.end - #this::#c.start)
                }
            })
            .collect();
        Layout { starts, dims, total: quote!(#this::DIM) }
    }
}

/// The DOF of a field, spanned at its type so that an unsupported type is
/// reported there.
fn dim(field: &Field) -> TokenStream {
    let krate = crate::path::root();
    if field.kind.is_inline() {
        return quote!(1usize);
    }
    let ty = &field.ty_f64;
    quote_spanned! {field.ty.span()=>
        <<#ty as #krate::Space>::Dim as #krate::Dimension>::DIM
    }
}

/// The name of the companion struct holding the named tangent.
fn companion_ident(input: &Input) -> Ident {
    format_ident!("{}Tangent", input.ident.unraw(), span = input.ident.span())
}

/// The scalar parameter of `lift` and `With`: `U`, or `V` when the struct's
/// own scalar is called `U`.
fn other_scalar(scalar: &Ident) -> Ident {
    Ident::new(if scalar == "U" { "V" } else { "U" }, Span::call_site())
}

fn expand(input: &Input) -> TokenStream {
    let krate = crate::path::root();
    let fields = input.fields.as_deref().expect("validated: named fields");
    let scalar = input.scalar.expect("validated: one type parameter");
    let ident = input.ident;
    let layout = Layout::new(input, fields);
    let total = &layout.total;
    let u = other_scalar(scalar);
    let Locals { d, other, out, v, n, first } = Locals::new();
    // the dual number `seed` and `tangent_jets` work on, and the slots
    // `seed` puts each direction in
    // (a name none of the struct's own generics has: generic parameter
    // names are not hygienic, so `struct S<J>` would clash with a fixed `J`)
    let taken: Vec<String> = input
        .generics
        .params
        .iter()
        .map(|p| match p {
            syn::GenericParam::Type(t) => t.ident.to_string(),
            syn::GenericParam::Const(c) => c.ident.to_string(),
            syn::GenericParam::Lifetime(l) => l.lifetime.ident.to_string(),
        })
        .collect();
    let jet_name = ["J", "K", "Dual", "EstimDual"]
        .into_iter()
        .find(|n| !taken.iter().any(|t| t == n))
        .unwrap_or("EstimDualScalar");
    let jets = Ident::new(jet_name, Span::mixed_site());
    let slots = Ident::new("slots", Span::mixed_site());

    let mut generics = input.generics.clone();
    generics.make_where_clause().predicates.push(syn::parse_quote!(#scalar: #krate::Real));
    let (impl_generics, ty_generics, where_clause) = generics.split_for_impl();

    let flat = fields.iter().all(|f| f.kind.is_flat());
    let companion = companion_ident(input);
    let (named_ty, named_ctor, companion_item) = if flat {
        (quote!(#ident<::core::primitive::f64>), quote!(#ident), None)
    } else {
        (quote!(#companion), quote!(#companion), Some(companion_struct(input, fields.iter())))
    };
    let vec64 = quote! {
        <<Self as #krate::Space>::Dim as #krate::Dimension>::Vector<::core::primitive::f64>
    };

    let mut field_entries = Vec::new();
    let mut lift = Vec::new();
    let mut oplus = Vec::new();
    let mut ominus = Vec::new();
    let mut seed = Vec::new();
    let mut tangent_jets = Vec::new();
    let mut origin = Vec::new();
    let mut normalize = Vec::new();
    let mut finite = Vec::new();
    let mut name = Vec::new();
    let mut unname = Vec::new();
    for (i, field) in fields.iter().enumerate() {
        let f = field.ident;
        let k = &layout.dims[i];
        let off = &layout.starts[i];
        let span = field.ty.span();
        let ty64 = &field.ty_f64;
        let label = field.name();
        let kind = Ident::new(field.kind.variant(), Span::call_site());
        field_entries.push(quote! {
            #krate::Field {
                name: #label,
                offset: #off,
                dim: #k,
                kind: #krate::FieldKind::#kind,
            }
        });
        origin.push(quote_spanned!(span=> #f: #krate::Space::origin()));
        finite.push(quote_spanned!(span=> #krate::Space::is_finite(&self.#f)));
        if field.kind.is_inline() {
            lift.push(quote! {
                #f: <#u as ::core::convert::From<::core::primitive::f64>>::from(
                    #krate::Real::re(&self.#f),
                )
            });
            name.push(quote!(#f: #v[#off]));
            unname.push(quote!(#out[#off] = #n.#f;));
        } else {
            lift.push(quote_spanned!(span=> #f: #krate::Space::lift::<#u>(&self.#f)));
            name.push(quote_spanned! {span=>
                #f: <#ty64 as #krate::Space>::name(
                    &#v.fixed_rows::<{ #k }>(#off).into_owned(),
                )
            });
            unname.push(quote_spanned! {span=>
                #out.fixed_rows_mut::<{ #k }>(#off)
                    .copy_from(&<#ty64 as #krate::Space>::unname(&#n.#f));
            });
        }
        let jet = quote!(<#jets as #krate::Derivatives>);
        match field.kind {
            Kind::Scalar => {
                seed.push(quote!(#f: #jet::seeded_at(#krate::Real::re(&self.#f), #slots.of(#first + #off))));
                tangent_jets.push(quote!(#out[#off] = #jet::minus_constant(&#d.#f, #krate::Real::re(&#other.#f));));
            }
            Kind::Angle => {
                seed.push(quote! {
                    #f: #krate::wrap_angle(#jet::seeded_at(#krate::Real::re(&self.#f), #slots.of(#first + #off)))
                });
                tangent_jets.push(quote! {
                    #out[#off] = #krate::wrap_angle(#jet::minus_constant(&#d.#f, #krate::Real::re(&#other.#f)));
                });
            }
            Kind::Vector | Kind::Rotation | Kind::Nested => {
                seed.push(quote_spanned!(span=> #f: #krate::Space::seed::<#jets>(&self.#f, #slots, #first + #off)));
                tangent_jets.push(quote_spanned! {span=>
                    #out.fixed_rows_mut::<{ #k }>(#off)
                        .copy_from(&#krate::Space::tangent_jets::<#jets>(&#d.#f, &#other.#f));
                });
            }
        }
        match field.kind {
            Kind::Scalar => {
                oplus.push(quote!(#f: self.#f + #d[#off]));
                ominus.push(quote!(#out[#off] = self.#f - #other.#f;));
            }
            Kind::Angle => {
                oplus.push(quote!(#f: #krate::wrap_angle(self.#f + #d[#off])));
                ominus.push(quote!(#out[#off] = #krate::wrap_angle(self.#f - #other.#f);));
                normalize.push(quote!(self.#f = #krate::wrap_angle(self.#f);));
            }
            Kind::Vector | Kind::Rotation | Kind::Nested => {
                oplus.push(quote_spanned! {span=>
                    #f: #krate::Space::oplus(
                        &self.#f,
                        &#d.fixed_rows::<{ #k }>(#off).into_owned(),
                    )
                });
                ominus.push(quote_spanned! {span=>
                    #out.fixed_rows_mut::<{ #k }>(#off)
                        .copy_from(&#krate::Space::ominus(&self.#f, &#other.#f));
                });
                normalize.push(quote_spanned!(span=> #krate::Space::normalize(&mut self.#f);));
            }
        }
    }
    let finite = if finite.is_empty() { quote!(true) } else { quote!(#(#finite)&&*) };
    let inherent = inherent_consts(input, true);

    quote! {
        #companion_item

        #[automatically_derived]
        impl #impl_generics #krate::Space for #ident #ty_generics #where_clause {
            type Scalar = #scalar;
            type Dim = #krate::nalgebra::Const<{ #total }>;
            type With<#u: #krate::Real> = #ident<#u>;
            type Named = #named_ty;

            const FIELDS: &'static [#krate::Field] = &[#(#field_entries),*];

            #[inline]
            fn lift<#u: #krate::Real>(&self) -> #ident<#u> {
                #ident { #(#lift),* }
            }

            #[inline]
            fn oplus(&self, #d: &#krate::Tangent<Self>) -> Self {
                Self { #(#oplus),* }
            }

            #[inline]
            fn ominus(&self, #other: &Self) -> #krate::Tangent<Self> {
                let mut #out = <#krate::Tangent<Self>>::zeros();
                #(#ominus)*
                #out
            }

            /// Field by field, so that each field seeds its own directions
            /// without jet arithmetic on the others.
            #[inline]
            fn seed<#jets: #krate::Derivatives>(
                &self,
                #slots: #krate::Slots<'_>,
                #first: usize,
            ) -> #ident<#jets> {
                #ident { #(#seed),* }
            }

            /// Field by field, each through its own space.
            #[inline]
            fn tangent_jets<#jets: #krate::Derivatives>(
                #d: &#ident<#jets>,
                #other: &Self,
            ) -> #krate::Tangent<#ident<#jets>> {
                let mut #out = <#krate::Tangent<#ident<#jets>>>::zeros();
                #(#tangent_jets)*
                #out
            }

            fn origin() -> Self {
                Self { #(#origin),* }
            }

            fn normalize(&mut self) {
                #(#normalize)*
            }

            fn is_finite(&self) -> bool {
                #finite
            }

            fn name(#v: &#vec64) -> #named_ty {
                #named_ctor { #(#name),* }
            }

            fn unname(#n: &#named_ty) -> #vec64 {
                let mut #out = <#vec64>::zeros();
                #(#unname)*
                #out
            }
        }

        #inherent
    }
}

/// `pub struct {Name}Tangent`: the named tangent of a struct with rotations
/// or nested states.
fn companion_struct<'a>(input: &Input, fields: impl Iterator<Item = &'a Field<'a>>) -> TokenStream {
    let krate = crate::path::root();
    let ident = input.ident.unraw();
    let companion = companion_ident(input);
    let vis = &input.original.vis;
    let mut all_known = true;
    let members: Vec<TokenStream> = fields
        .map(|field| {
            let f = field.ident;
            let fvis = &field.original.vis;
            let ty64 = &field.ty_f64;
            let ty = if field.kind.is_inline() {
                quote!(::core::primitive::f64)
            } else {
                all_known &= field.kind != Kind::Nested;
                quote_spanned!(field.ty.span()=> #krate::Named<#ty64>)
            };
            let doc = format!("The tangent components of field `{}`.", field.name());
            quote! {
                #[doc = #doc]
                #fvis #f: #ty
            }
        })
        .collect();
    let doc = format!(
        "The tangent of [`{ident}`] with its fields named, generated by `#[derive(State)]`: \
         `f64` for a scalar or angle field, the field's own named tangent otherwise (a \
         rotation vector `Vector3<f64>` for a `UnitQuaternion`).\n\n\
         This is `Space::Named` of `{ident}`: standard deviations, noise levels and errors \
         by field name."
    );
    // `PartialEq` is only known to hold when no field is a nested state
    // (whose named tangent may not implement it).
    let partial_eq = all_known.then(|| quote!(, ::core::cmp::PartialEq));
    quote! {
        #[doc = #doc]
        #[derive(::core::clone::Clone, ::core::fmt::Debug #partial_eq)]
        #vis struct #companion {
            #(#members),*
        }
    }
}

/// `impl Pose<T> { pub const DIM: usize; pub const X: Range<usize>; .. }`,
/// each range starting where the previous one ends. In the fallback after an
/// error (`real == false`) every range is `0..0`.
fn inherent_consts(input: &Input, real: bool) -> TokenStream {
    let ident = input.ident;
    let label = ident.unraw();
    let (impl_generics, ty_generics, where_clause) = input.generics.split_for_impl();
    let dim_doc = format!(
        "The tangent dimension of [`{label}`]: its degrees of freedom, the size of its \
         covariance."
    );
    let mut seen = BTreeSet::new();
    let mut end = quote!(0usize);
    let mut ranges = Vec::new();
    for field in input.fields.iter().flatten() {
        let name = field.const_name();
        if name == "DIM" || !seen.insert(name) {
            continue;
        }
        let c = field.const_ident();
        let range = if real {
            let d = dim(field);
            if ranges.is_empty() { quote!(0usize..#d) } else { quote!(#end..#end + #d) }
        } else {
            quote!(0usize..0usize)
        };
        let doc = format!("Tangent indices of field `{}`, for covariance blocks.", field.name());
        ranges.push(quote! {
            #[doc = #doc]
            pub const #c: ::core::ops::Range<usize> = #range;
        });
        end = quote!(Self::#c.end);
    }
    let total = if real { end } else { quote!(0usize) };
    quote! {
        impl #impl_generics #ident #ty_generics #where_clause {
            #[doc = #dim_doc]
            pub const DIM: usize = #total;
            #(#ranges)*
        }
    }
}

/// After an error: a `Space` impl with no degrees of freedom and the
/// inherent constants, so that uses of the struct elsewhere do not add
/// errors of their own.
fn fallback(input: &Input) -> TokenStream {
    let krate = crate::path::root();
    let scalar = input.scalar.expect("checked: one type parameter");
    let ident = input.ident;
    let u = other_scalar(scalar);
    let mut generics = input.generics.clone();
    generics.make_where_clause().predicates.push(syn::parse_quote!(#scalar: #krate::Real));
    let (impl_generics, ty_generics, where_clause) = generics.split_for_impl();
    let vec64 = quote! {
        <<Self as #krate::Space>::Dim as #krate::Dimension>::Vector<::core::primitive::f64>
    };
    let companion = input.fields.as_ref().and_then(|fields| {
        if fields.iter().all(|f| f.kind.is_flat()) {
            None
        } else {
            Some(companion_struct(input, fields.iter().filter(|f| f.uses_scalar)))
        }
    });
    let inherent = inherent_consts(input, false);
    let unreachable = quote!(::core::unreachable!("#[derive(State)] failed"));
    quote! {
        #companion

        #[automatically_derived]
        impl #impl_generics #krate::Space for #ident #ty_generics #where_clause {
            type Scalar = #scalar;
            type Dim = #krate::nalgebra::Const<0>;
            type With<#u: #krate::Real> = #ident<#u>;
            type Named = ();
            const FIELDS: &'static [#krate::Field] = &[];
            fn lift<#u: #krate::Real>(&self) -> #ident<#u> {
                #unreachable
            }
            fn oplus(&self, _: &#krate::Tangent<Self>) -> Self {
                #unreachable
            }
            fn ominus(&self, _: &Self) -> #krate::Tangent<Self> {
                #unreachable
            }
            fn origin() -> Self {
                #unreachable
            }
            fn is_finite(&self) -> bool {
                #unreachable
            }
            fn name(_: &#vec64) {}
            fn unname(_: &()) -> #vec64 {
                #unreachable
            }
        }

        #inherent
    }
}
