//! The parsed input: the struct, its scalar parameter and its fields, each
//! keeping the syn node it came from so that errors point at user code.

use crate::attr::{self, FieldAttrs};
use proc_macro2::Span;
use syn::ext::IdentExt;
use syn::visit_mut::{self, VisitMut};
use syn::{Data, DeriveInput, Error, Fields, GenericParam, Generics, Ident, Type};

/// A struct `#[derive(State)]` was applied to.
pub struct Input<'a> {
    /// The whole item.
    pub original: &'a DeriveInput,
    /// The struct's name.
    pub ident: &'a Ident,
    /// Its generics, as written.
    pub generics: &'a Generics,
    /// The scalar type parameter, when the struct has exactly one type
    /// parameter (whether or not it also has invalid lifetime or const ones).
    pub scalar: Option<&'a Ident>,
    /// The named fields, in declaration order; `None` for a tuple or unit
    /// struct, an enum or a union.
    pub fields: Option<Vec<Field<'a>>>,
}

/// One named field.
pub struct Field<'a> {
    /// The field as written.
    pub original: &'a syn::Field,
    /// Its name.
    pub ident: &'a Ident,
    /// Its type, as written.
    pub ty: &'a Type,
    /// Its `#[angle]` attribute, if any.
    pub attrs: FieldAttrs<'a>,
    /// What kind of space it is, read from the syntax.
    pub kind: Kind,
    /// The type with the scalar parameter replaced by `f64`, for const
    /// expressions (which may not mention a generic parameter on stable).
    pub ty_f64: Type,
    /// Whether the type mentions the scalar parameter at all.
    pub uses_scalar: bool,
}

/// The kind of a field, as far as the syntax tells.
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Exactly the scalar `T`: 1 DOF, flat.
    Scalar,
    /// `#[angle] T`: 1 DOF, wrapped.
    Angle,
    /// `SVector<T, N>`, `Vector1<T>` ... `Vector6<T>`: flat, delegated.
    Vector,
    /// `UnitQuaternion<T>`: 3 DOF, delegated.
    Rotation,
    /// Anything else: delegated to the type's own `Space` impl.
    Nested,
}

impl Kind {
    /// The `estim_core::FieldKind` variant name.
    pub fn variant(self) -> &'static str {
        match self {
            Kind::Scalar => "Scalar",
            Kind::Angle => "Angle",
            Kind::Vector => "Vector",
            Kind::Rotation => "Rotation",
            Kind::Nested => "Nested",
        }
    }

    /// Whether the field is one number of the scalar type, handled inline
    /// rather than through its `Space` impl.
    pub fn is_inline(self) -> bool {
        matches!(self, Kind::Scalar | Kind::Angle)
    }

    /// Whether the field's named tangent is its own type over `f64`, so that
    /// a struct of such fields can be its own named tangent.
    pub fn is_flat(self) -> bool {
        matches!(self, Kind::Scalar | Kind::Angle | Kind::Vector)
    }
}

impl<'a> Input<'a> {
    /// Parses the derive input. Shape and attribute mistakes go into
    /// `errors`; whatever could be read is returned for further checks.
    pub fn from_syn(node: &'a DeriveInput, errors: &mut Vec<Error>) -> Self {
        let mut types = node.generics.params.iter().filter_map(|p| match p {
            GenericParam::Type(t) => Some(&t.ident),
            _ => None,
        });
        let scalar = match (types.next(), types.next()) {
            (Some(t), None) => Some(t),
            _ => None,
        };
        if let Some(attr) = node.attrs.iter().find(|a| a.path().is_ident("angle")) {
            errors
                .push(Error::new_spanned(attr, "`#[angle]` goes on a field of the scalar type, not on the whole item"));
        }
        let fields = match &node.data {
            Data::Struct(data) => match &data.fields {
                Fields::Named(named) => Some(named.named.iter().map(|f| Field::from_syn(f, scalar, errors)).collect()),
                Fields::Unnamed(unnamed) => {
                    errors.push(shape_error(unnamed));
                    None
                }
                Fields::Unit => {
                    errors.push(shape_error(&node.ident));
                    None
                }
            },
            Data::Enum(data) => {
                errors.push(shape_error(data.enum_token));
                None
            }
            Data::Union(data) => {
                errors.push(shape_error(data.union_token));
                None
            }
        };
        Input { original: node, ident: &node.ident, generics: &node.generics, scalar, fields }
    }
}

fn shape_error(tokens: impl quote::ToTokens) -> Error {
    Error::new_spanned(tokens, "State can only be derived for structs with named fields")
}

impl<'a> Field<'a> {
    fn from_syn(node: &'a syn::Field, scalar: Option<&Ident>, errors: &mut Vec<Error>) -> Self {
        let attrs = attr::field_attrs(&node.attrs, errors);
        let ty = &node.ty;
        let mut ty_f64 = ty.clone();
        let uses_scalar = match scalar {
            Some(scalar) => {
                let mut subst = Substitute { scalar, found: false };
                subst.visit_type_mut(&mut ty_f64);
                subst.found
            }
            None => false,
        };
        let kind = match scalar {
            Some(scalar) if is_scalar(ty, scalar) => {
                if attrs.angle.is_some() {
                    Kind::Angle
                } else {
                    Kind::Scalar
                }
            }
            _ => match last_segment(ty).map(|s| s.to_string()).as_deref() {
                Some("UnitQuaternion") => Kind::Rotation,
                Some("SVector" | "Vector1" | "Vector2" | "Vector3" | "Vector4" | "Vector5" | "Vector6") => Kind::Vector,
                _ => Kind::Nested,
            },
        };
        Field {
            original: node,
            ident: node.ident.as_ref().expect("named fields have identifiers"),
            ty,
            attrs,
            kind,
            ty_f64,
            uses_scalar,
        }
    }

    /// The field's name as a string, without any `r#`.
    pub fn name(&self) -> String {
        self.ident.unraw().to_string()
    }

    /// The name of the inherent constant holding the field's tangent range:
    /// the field name in UPPER_SNAKE_CASE.
    pub fn const_name(&self) -> String {
        upper_snake(&self.name())
    }

    /// The inherent constant's identifier.
    pub fn const_ident(&self) -> Ident {
        Ident::new(&self.const_name(), self.ident.span())
    }
}

/// `heading_rate` and `headingRate` both become `HEADING_RATE`.
fn upper_snake(name: &str) -> String {
    let mut out = String::with_capacity(name.len() + 4);
    let mut prev_lower = false;
    for c in name.chars() {
        if c.is_uppercase() && prev_lower {
            out.push('_');
        }
        prev_lower = c.is_lowercase() || c.is_ascii_digit();
        out.extend(c.to_uppercase());
    }
    out
}

/// Strips parentheses and invisible groups around a type.
fn peel(mut ty: &Type) -> &Type {
    loop {
        match ty {
            Type::Paren(p) => ty = &p.elem,
            Type::Group(g) => ty = &g.elem,
            _ => return ty,
        }
    }
}

/// Whether `ty` is exactly the scalar parameter.
pub fn is_scalar(ty: &Type, scalar: &Ident) -> bool {
    matches!(peel(ty), Type::Path(p) if p.qself.is_none() && p.path.is_ident(scalar))
}

/// The last path segment's name of a path type (`Vector3` in
/// `nalgebra::Vector3<T>`).
fn last_segment(ty: &Type) -> Option<&Ident> {
    match peel(ty) {
        Type::Path(p) if p.qself.is_none() => p.path.segments.last().map(|s| &s.ident),
        _ => None,
    }
}

/// Replaces the scalar parameter by `f64`, keeping its span, and records
/// whether it occurred.
struct Substitute<'a> {
    scalar: &'a Ident,
    found: bool,
}

impl VisitMut for Substitute<'_> {
    fn visit_type_mut(&mut self, ty: &mut Type) {
        if is_scalar(ty, self.scalar) {
            let span: Span = self.scalar_span(ty);
            *ty = syn::parse_quote_spanned!(span=> ::core::primitive::f64);
            self.found = true;
            return;
        }
        visit_mut::visit_type_mut(self, ty);
    }
}

impl Substitute<'_> {
    fn scalar_span(&self, ty: &Type) -> Span {
        match peel(ty) {
            Type::Path(p) => p.path.segments[0].ident.span(),
            _ => self.scalar.span(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::upper_snake;

    #[test]
    fn upper_snake_case() {
        assert_eq!(upper_snake("heading"), "HEADING");
        assert_eq!(upper_snake("gyro_bias"), "GYRO_BIAS");
        assert_eq!(upper_snake("gyroBias"), "GYRO_BIAS");
        assert_eq!(upper_snake("v2x"), "V2X");
    }
}
