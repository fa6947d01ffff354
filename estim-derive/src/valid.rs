//! Checks on the parsed input that the syntax alone does not enforce.

use crate::ast::{Field, Input, Kind};
use std::collections::BTreeMap;
use syn::{Error, GenericParam};

const GENERICS: &str = "State needs exactly one type parameter, the scalar (e.g. `struct Pose<T>`)";

impl Input<'_> {
    /// Pushes one error per mistake into `errors`.
    pub fn validate(&self, errors: &mut Vec<Error>) {
        if self.fields.is_none() {
            // not a struct with named fields: that error alone says it
            return;
        }
        self.check_generics(errors);
        let (Some(scalar), Some(fields)) = (self.scalar, &self.fields) else {
            return;
        };
        let mut consts = BTreeMap::<String, &Field>::new();
        for field in fields {
            if !field.uses_scalar {
                errors.push(Error::new_spanned(
                    field.original,
                    format!(
                        "field `{}` does not use the scalar `{scalar}`; every field of a State \
                         must be over the scalar ({scalar}, SVector<{scalar}, N>, \
                         UnitQuaternion<{scalar}>, or a nested State)",
                        field.name(),
                    ),
                ));
            }
            if let Some(angle) = field.attrs.angle
                && field.kind != Kind::Angle
            {
                errors.push(Error::new_spanned(
                    angle,
                    format!(
                        "`#[angle]` only applies to a field of the scalar type `{scalar}` \
                         (one wrapped number); field `{}` has another type",
                        field.name(),
                    ),
                ));
            }
            let name = field.const_name();
            if name == "DIM" {
                errors.push(Error::new_spanned(
                    field.ident,
                    format!(
                        "field `{}` clashes with the generated constant `{}::DIM` (the tangent \
                         dimension); rename the field",
                        field.name(),
                        self.ident,
                    ),
                ));
            } else if let Some(first) = consts.get(&name) {
                errors.push(Error::new_spanned(
                    field.ident,
                    format!(
                        "fields `{}` and `{}` would both get the range constant `{}::{name}`; \
                         rename one",
                        first.name(),
                        field.name(),
                        self.ident,
                    ),
                ));
            } else {
                consts.insert(name, field);
            }
        }
    }

    fn check_generics(&self, errors: &mut Vec<Error>) {
        let params = &self.generics.params;
        if params.is_empty() {
            errors.push(Error::new_spanned(self.ident, GENERICS));
            return;
        }
        let mut seen_type = false;
        for param in params {
            let bad = match param {
                GenericParam::Type(_) => std::mem::replace(&mut seen_type, true),
                GenericParam::Lifetime(_) | GenericParam::Const(_) => true,
            };
            if bad {
                errors.push(Error::new_spanned(param, GENERICS));
            }
        }
    }

    /// Whether a fallback `Space` impl can be written after an error: the
    /// item is a struct (of any shape) with exactly one type parameter.
    /// Enums and unions get none; they are not states in the making, and
    /// the impl's `Clone + Debug` bounds would only add errors.
    pub fn wants_fallback(&self) -> bool {
        matches!(self.original.data, syn::Data::Struct(_)) && self.scalar.is_some() && self.generics.params.len() == 1
    }
}
